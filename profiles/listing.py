"""`fleetsafe profiles`: list the shipped airframe profiles and policies."""

from __future__ import annotations

import argparse
import sys

from profiles.loading import (
    ProfileError,
    list_airframes,
    list_policies,
    load_airframe_with_hash,
    load_policy_with_hash,
)
from profiles.models import FixedRegion


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--hashes", action="store_true", help="also print each file's sha256 (as logged)"
    )


def render_listing(hashes: bool = False) -> str:
    lines = [
        "Airframe profiles (profiles/data/airframes/)",
        f"  {'id':<17} {'name':<36} {'mass (kg)':>9} {'v_max (m/s)':>11}  orientations (tilt °)",
    ]
    for airframe_id in list_airframes():
        loaded = load_airframe_with_hash(airframe_id)
        a = loaded.model
        tilts = ", ".join(f"{m.tilt_deg:g}" for m in a.impact_models)
        lines.append(f"  {a.id:<17} {a.name:<36} {a.mass_kg:9.3f} {a.max_speed_mps:11.1f}  {tilts}")
        if hashes:
            lines.append(f"  {'':<17} sha256 {loaded.sha256}")
    lines += [
        "",
        "Policies (profiles/data/policies/)",
        f"  {'id':<19} {'metric':<8} {'model':<6} {'transient':<9} {'factor':>6}  "
        "region selection, zones",
    ]
    for policy_id in list_policies():
        loaded_p = load_policy_with_hash(policy_id)
        p = loaded_p.model
        sel = p.region_selection
        region = f"fixed {sel.region}" if isinstance(sel, FixedRegion) else "altitude bands"
        transient = "on" if p.transient_contact else "off"
        lines.append(
            f"  {p.id:<19} {p.force_metric.value:<8} {p.impact_model.value:<6} {transient:<9} "
            f"{p.safety_factor:6.2f}  {region}, {len(p.zones)} zone(s)"
        )
        if hashes:
            lines.append(f"  {'':<19} sha256 {loaded_p.sha256}")
    lines += ["", "Safety card: fleetsafe caps --profile ID --policy ID"]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    try:
        sys.stdout.write(render_listing(args.hashes))
    except ProfileError as exc:  # a broken shipped file: say which
        print(f"fleetsafe profiles: {exc}", file=sys.stderr)
        return 2
    return 0
