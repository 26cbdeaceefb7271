"""The `fleetsafe caps` command: its arguments, and the card from the cache or computed.

Kept apart from `profiles.card` so that a cached card (`profiles.card_cache`) is printed
without importing numpy, scipy or pydantic; on a miss the card is computed, printed and stored.
`--no-cache` computes it whatever the cache holds (and stores nothing).
"""

from __future__ import annotations

import argparse
import sys

DISTANCES_M = (1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0)  # profiles.card's default


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", default="cognifly-carbon", help="airframe id or TOML path")
    parser.add_argument("--policy", default="default", help="policy id or TOML path")
    parser.add_argument("--regions", default=None, help="body-region TOML (default: shipped)")
    parser.add_argument(
        "--speed-table", action="store_true", help="also print predicted force against speed"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print the card as JSON (schema fleetsafe-caps/1, docs/caps.schema.json): every "
        "number at full precision, with flags, fit ranges and the files' sha256",
    )
    parser.add_argument(
        "--distance", type=float, action="append", default=None, metavar="M",
        help="distance(s) for the separation table (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--no-cache",
        action="store_true",
        help="compute the card even if a card for the same files, options and code is cached",
    )


def compute(args: argparse.Namespace) -> str | None:
    """The card's text, or None after printing why the files cannot be used."""
    from profiles.card import render_card
    from profiles.loading import (
        ProfileError,
        load_airframe_with_hash,
        load_body_regions_with_hash,
        load_policy_with_hash,
    )

    try:
        reg = load_body_regions_with_hash(args.regions)
        af = load_airframe_with_hash(args.profile)
        pol = load_policy_with_hash(args.policy, reg.model)
    except ProfileError as exc:
        print(f"fleetsafe caps: {exc}", file=sys.stderr)
        return None
    distances = args.distance if args.distance else DISTANCES_M
    if args.json:
        from profiles.card_json import card_json

        return card_json(af, pol, reg, distances)
    return render_card(af, pol, reg, args.speed_table, distances)


def run(args: argparse.Namespace) -> int:
    from profiles import card_cache

    options = ("json" if args.json else "text", args.speed_table, args.distance)
    key = (
        None
        if args.no_cache
        else card_cache.card_key(args.profile, args.policy, args.regions, options)
    )
    card = card_cache.get(key) if key is not None else None
    if card is None:
        card = compute(args)
        if card is None:
            return 2
        if key is not None:
            card_cache.put(key, card)
    sys.stdout.write(card)
    return 0
