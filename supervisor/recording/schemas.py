"""The log's protobuf schemas, built in code (no protoc): one file, `fleetsafe/log.proto`.

Every MCAP channel carries one of these messages with schema encoding `protobuf` and the
serialized `FileDescriptorSet` as schema data, so Foxglove, rerun and `mcap_protobuf` decode
the log without fleetsafe installed. Field numbers are stable: never renumber, only add.
Units are SI and in the field names; stamps are int64 nanoseconds (a never-received input is
logged as the core's NEVER, a large negative number).
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "fleetsafe.log"
FILE_NAME = "fleetsafe/log.proto"

_F = descriptor_pb2.FieldDescriptorProto
_SCALARS = {
    "double": _F.TYPE_DOUBLE,
    "int64": _F.TYPE_INT64,
    "uint64": _F.TYPE_UINT64,
    "uint32": _F.TYPE_UINT32,
    "int32": _F.TYPE_INT32,
    "bool": _F.TYPE_BOOL,
    "string": _F.TYPE_STRING,
    "bytes": _F.TYPE_BYTES,
}

# message name -> [(field name, type, repeated)]; field numbers follow list order from 1.
MESSAGES: dict[str, list[tuple[str, str, bool]]] = {
    "Vector3": [("x", "double", False), ("y", "double", False), ("z", "double", False)],
    "Quaternion": [
        ("w", "double", False),
        ("x", "double", False),
        ("y", "double", False),
        ("z", "double", False),
    ],
    "Pose": [
        ("recv_ns", "int64", False),
        ("stamp_ns", "int64", False),
        ("drone_id", "string", False),
        ("position_m", "Vector3", False),
        ("orientation_wxyz", "Quaternion", False),
        ("velocity_mps", "Vector3", False),
        ("speed_mps", "double", False),  # |velocity|, for plotting
        ("key", "string", False),  # the zenoh key it arrived on
    ],
    "VelocityCommand": [
        ("recv_ns", "int64", False),
        ("stamp_ns", "int64", False),
        ("drone_id", "string", False),
        ("velocity_mps", "Vector3", False),
        ("yaw_rate_rps", "double", False),
        ("speed_mps", "double", False),
        ("key", "string", False),
    ],
    "Person": [
        ("id", "string", False),
        ("position_m", "Vector3", False),
        ("velocity_mps", "Vector3", False),  # absent when not reported
        ("height_m", "double", False),  # NaN when not reported
        ("position_sigma_m", "double", False),
    ],
    "Detections": [
        ("recv_ns", "int64", False),
        ("stamp_ns", "int64", False),
        ("source_id", "string", False),
        ("persons", "Person", True),
        ("key", "string", False),
    ],
    "Rejected": [
        ("recv_ns", "int64", False),
        ("kind", "string", False),  # pose | cmd_vel | detections | rejected
        ("key", "string", False),
        ("drone_id", "string", False),
        ("source_id", "string", False),
        ("reason", "string", False),
        ("has_drone_id", "bool", False),
        ("has_source_id", "bool", False),
    ],
    "Decision": [
        ("stamp_ns", "int64", False),
        ("drone_id", "string", False),
        ("batch_seq", "uint64", False),
        ("row", "uint32", False),
        ("cap_mps", "double", False),
        ("binding", "string", False),
        ("binding_code", "int32", False),
        ("reason", "string", False),
        ("platform_cap_mps", "double", False),
        ("zone_cap_mps", "double", False),
        ("force_cap_mps", "double", False),
        ("separation_cap_mps", "double", False),
        ("limited_velocity_mps", "Vector3", False),
        ("limited_yaw_rate_rps", "double", False),
        ("limited_speed_mps", "double", False),
        ("command_velocity_mps", "Vector3", False),
        ("command_stamp_ns", "int64", False),
        ("pose_stamp_ns", "int64", False),
        ("nearest_person_id", "string", False),
        ("nearest_source_id", "string", False),
        ("nearest_distance_m", "double", False),
        ("body_region", "string", False),
        ("impact_tilt_deg", "double", False),
        ("tilt_deg", "double", False),
        ("zone_id", "string", False),
        ("stale_source_id", "string", False),
        ("flags", "uint32", False),
        ("flag_labels", "string", True),
        ("model_index", "int32", False),
        ("batch_rows", "uint32", False),  # rows of this batch that were logged
        ("fleet_row", "uint32", False),  # the drone's row in the fleet (Session.drones)
        ("batch_size", "uint32", False),  # rows the batch was decided for
        # on a batch's first logged row, when it was decided for a subset of the fleet:
        # the fleet rows it covered, in batch order (decide(..., rows=subset_rows))
        ("subset_rows", "uint32", True),
    ],
    "Checkpoint": [
        ("record_count", "uint64", False),  # chained records before this checkpoint
        ("chain_sha256", "bytes", False),  # running hash after those records
        ("key_id", "string", False),  # signing key name, empty when unsigned
        ("hmac_sha256", "bytes", False),
        ("final", "bool", False),  # written on close or rotation: nothing follows
        ("dropped_total", "uint64", False),  # records the queue refused since start
        ("file_seq", "uint32", False),
        ("stamp_ns", "int64", False),
        # Ed25519 (supervisor/recording/signing.py): the signature, who signed, their key
        ("ed25519_signature", "bytes", False),
        ("signer_fingerprint", "string", False),
        ("signer_public_key", "bytes", False),  # raw 32 bytes; trusted only if given --trust
    ],
    "DroneSlot": [("id", "string", False), ("airframe_id", "string", False)],
    "SourceSpec": [
        ("id", "string", False),
        ("timeout_ns", "int64", False),
        ("required", "bool", False),
        ("has_coverage", "bool", False),
        ("coverage_xy_m", "double", True),  # x0, y0, x1, y1, ...
    ],
    "ArtifactRef": [
        ("kind", "string", False),  # airframe | body_regions | policy | config
        ("name", "string", False),  # the MCAP attachment name
        ("media_type", "string", False),
        ("sha256", "string", False),  # hex digest of the attachment bytes
        ("source", "string", False),
    ],
    "Session": [
        ("session_id", "string", False),
        ("file_seq", "uint32", False),
        ("supervisor_id", "string", False),
        ("supervisor_version", "string", False),
        ("config_json", "string", False),
        ("drones", "DroneSlot", True),
        ("sources", "SourceSpec", True),
        ("default_source_timeout_ns", "int64", False),
        ("pose_timeout_ns", "int64", False),
        ("command_timeout_ns", "int64", False),
        ("detection_timeout_ns", "int64", False),
        ("artifacts", "ArtifactRef", True),
        ("prev_file", "string", False),
        ("prev_chain_sha256", "bytes", False),  # the previous file's final running hash
        ("start_ns", "int64", False),
        ("recorder_config_json", "string", False),
        ("signing_scheme", "string", False),  # "ed25519", "hmac-sha256" or "" (unsigned)
        ("signing_key_fingerprint", "string", False),  # Ed25519: of the key at file start
        # the recorder marks where its full queue dropped records (RecorderDropsBegin,
        # RecorderResync); false in logs written before it did
        ("marks_drops", "bool", False),
    ],
    # the first record after the Session in a rotated file: the records of the files before it
    # that still determine the core's input state (supervisor/recording/snapshot.py), as written
    "SnapshotEntry": [
        ("topic", "string", False),
        ("schema", "string", False),  # message name in this package, e.g. Pose
        ("log_time_ns", "int64", False),
        ("data", "bytes", False),  # the record's bytes, exactly as chained in its own file
        ("file_seq", "uint32", False),  # where it was written: file and chain sequence
        ("sequence", "uint32", False),
    ],
    "Snapshot": [
        ("file_seq", "uint32", False),
        ("stamp_ns", "int64", False),
        ("entries", "SnapshotEntry", True),  # per source, then per drone, each in write order
    ],
    # The first record after a Session, when the writer process died and was restarted: the
    # items (inputs and decision batches) its loss took, counted since its last checkpoint.
    # The file's Snapshot record (before it) holds the state the recorder had seen, so the
    # file audits on its own like any rotated one.
    "RecorderGap": [
        ("stamp_ns", "int64", False),
        ("lost_records", "uint64", False),  # items: an input, or one decision batch
        ("since_ns", "int64", False),  # the dead writer's last flushed checkpoint
        ("previous_file", "string", False),
        ("reason", "string", False),
    ],
    # Where the recorder's full queue began to drop records (topic /fleetsafe/recorder_drops):
    # the records after it may have been decided on inputs the log lacks, until the
    # RecorderResync that ends the run
    "RecorderDropsBegin": [
        ("stamp_ns", "int64", False),
        ("dropped_before", "uint64", False),  # the recorder's drop count before this run
    ],
    # The end of a run of dropped records (topic /fleetsafe/recorder_resync): every input of
    # the keys that lost one in the run, as the supervisor last met it (each key's last
    # accepted input and last refusal, in the order it met them), so that replay's input
    # state is again the supervisor's
    "RecorderResync": [
        ("stamp_ns", "int64", False),
        ("dropped_records", "uint64", False),  # the recorder's drop count at this point
        ("since_ns", "int64", False),  # the run's first drop
        ("entries", "SnapshotEntry", True),  # file_seq: this file's, sequence 0 (never written)
    ],
    # An operator or interlock stop, a release, or a refused stop message, as the supervisor's
    # latch met it (supervisor/stops/record.py), on /fleetsafe/stops
    "StopEvent": [
        ("recv_ns", "int64", False),
        ("event", "string", False),  # stop | release | refused
        ("stop_id", "string", False),
        ("scope_kind", "string", False),  # fleet | zone | drone ("" for a refusal)
        ("scope_target", "string", False),  # the zone or drone id
        ("zone_polygon_xy_m", "double", True),  # x0, y0, x1, y1, ... (a zone stop)
        ("zone_z_m", "double", True),  # [lo, hi] (a zone stop)
        ("action", "string", False),  # hold | land
        ("operator_id", "string", False),
        ("reason", "string", False),
        ("stamp_ns", "int64", False),  # the message's own stamp
        ("released_stop_ids", "string", True),
        ("refusal", "string", False),
        ("message", "string", False),  # a refusal: stop | release | heartbeat
        ("payload", "bytes", False),  # a stop: the signed message, verifiable with its key
    ],
    # A decision batch's logged rows as columns, one record per batch on /fleetsafe/decisions
    # (the recorder's `decision_records = "per_batch"`, the default): the `Decision` fields
    # above, one entry per logged row (vectors flattened x0, y0, z0, x1, ...). Row k of this
    # record is the `Decision` the per-drone format would have written for that row, its
    # `flag_labels` spelled from `flags` (supervisor/core/reasons.py) and `batch_rows` the
    # number of rows here (replay/decision_rows.py expands it).
    "Decisions": [
        ("stamp_ns", "int64", False),
        ("batch_seq", "uint64", False),
        ("batch_size", "uint32", False),
        ("subset_rows", "uint32", True),
        ("row", "uint32", True),
        ("fleet_row", "uint32", True),
        ("drone_id", "string", True),
        ("cap_mps", "double", True),
        ("binding", "string", True),
        ("binding_code", "int32", True),
        ("reason", "string", True),
        ("platform_cap_mps", "double", True),
        ("zone_cap_mps", "double", True),
        ("force_cap_mps", "double", True),
        ("separation_cap_mps", "double", True),
        ("limited_velocity_mps", "double", True),  # x0, y0, z0, x1, ...
        ("limited_yaw_rate_rps", "double", True),
        ("limited_speed_mps", "double", True),
        ("command_velocity_mps", "double", True),  # x0, y0, z0, x1, ...
        ("command_stamp_ns", "int64", True),
        ("pose_stamp_ns", "int64", True),
        ("nearest_person_id", "string", True),
        ("nearest_source_id", "string", True),
        ("nearest_distance_m", "double", True),
        ("body_region", "string", True),
        ("impact_tilt_deg", "double", True),
        ("tilt_deg", "double", True),
        ("zone_id", "string", True),
        ("stale_source_id", "string", True),
        ("flags", "uint32", True),
        ("model_index", "int32", True),
    ],
    # A run of consecutive applied commands as columns, one record on /fleetsafe/commands
    # (the recorder's `input_records = "per_batch"`, the default): entry k is the
    # `VelocityCommand` the per-input format would have written for the k-th command of the
    # run, its `speed_mps` the norm of its velocity (supervisor/recording/input_columns.py
    # spells it back). Field for field: `recv_ns`, `stamp_ns`, `drone_id`, `key`, the
    # velocity flattened x0, y0, z0, x1, ..., `yaw_rate_rps`.
    "Commands": [
        ("recv_ns", "int64", True),
        ("stamp_ns", "int64", True),
        ("drone_id", "string", True),
        ("key", "string", True),
        ("velocity_mps", "double", True),  # x0, y0, z0, x1, ...
        ("yaw_rate_rps", "double", True),
    ],
    # A run of consecutive applied poses as columns, one record on /fleetsafe/poses, as
    # `Commands`: the `Pose` fields, the vectors flattened (orientation w0, x0, y0, z0, w1, ...).
    "Poses": [
        ("recv_ns", "int64", True),
        ("stamp_ns", "int64", True),
        ("drone_id", "string", True),
        ("key", "string", True),
        ("position_m", "double", True),  # x0, y0, z0, x1, ...
        ("orientation_wxyz", "double", True),  # w0, x0, y0, z0, w1, ...
        ("velocity_mps", "double", True),  # x0, y0, z0, x1, ...
    ],
}


def file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3")
    for msg_name, fields in MESSAGES.items():
        msg = fd.message_type.add(name=msg_name)
        for number, (name, ftype, repeated) in enumerate(fields, start=1):
            f = msg.field.add(name=name, number=number, json_name=_camel(name))
            f.label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
            if ftype in _SCALARS:
                f.type = _SCALARS[ftype]
            else:
                f.type = _F.TYPE_MESSAGE
                f.type_name = f".{PACKAGE}.{ftype}"
    return fd


def _camel(name: str) -> str:
    head, *rest = name.split("_")
    return head + "".join(p.capitalize() for p in rest)


def descriptor_set_bytes() -> bytes:
    """The MCAP schema data of every channel: a FileDescriptorSet of `fleetsafe/log.proto`."""
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(file_descriptor())
    return fds.SerializeToString(deterministic=True)


def _build() -> dict[str, Any]:
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file_descriptor())
    return {
        name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{name}"))
        for name in MESSAGES
    }


CLASSES: dict[str, Any] = _build()
SCHEMA_DATA = descriptor_set_bytes()

PoseMsg = CLASSES["Pose"]
VelocityCommandMsg = CLASSES["VelocityCommand"]
DetectionsMsg = CLASSES["Detections"]
RejectedMsg = CLASSES["Rejected"]
DecisionMsg = CLASSES["Decision"]
DecisionsMsg = CLASSES["Decisions"]
CommandsMsg = CLASSES["Commands"]
PosesMsg = CLASSES["Poses"]
CheckpointMsg = CLASSES["Checkpoint"]
SessionMsg = CLASSES["Session"]
RecorderGapMsg = CLASSES["RecorderGap"]
SnapshotMsg = CLASSES["Snapshot"]
RecorderDropsBeginMsg = CLASSES["RecorderDropsBegin"]
RecorderResyncMsg = CLASSES["RecorderResync"]
StopEventMsg = CLASSES["StopEvent"]


def full_name(message: str) -> str:
    return f"{PACKAGE}.{message}"
