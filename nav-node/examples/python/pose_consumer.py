"""A guidance consumer of nav-node's poses in Python, with the official iceoryx2 bindings.

    pip install iceoryx2==0.10.0
    python nav-node/examples/python/pose_consumer.py [--prefix NAME] [--count N]

Written against the committed C header nav-node/msgs/include/nav_msgs.h: the service and type
names are its NAV_* string macros, and the ctypes layout below is checked against every size and
offset assertion in it before anything is received, so a layout change cannot go unnoticed.
"""

import argparse
import ctypes
import os
import re
import sys
import time

import iceoryx2 as iox2

HEADER = os.path.join(os.path.dirname(__file__), "..", "..", "msgs", "include", "nav_msgs.h")


def read_header(path):
    text = open(path).read()
    macros = dict(re.findall(r'#define (NAV_\w+) "([^"]*)"', text))
    numbers = {k: int(v) for k, v in re.findall(r"#define (NAV_\w+) (\d+)\s*$", text, re.M)}
    numbers.update({k: 1 << int(v) for k, v in re.findall(r"#define (NAV_\w+) \(1 << (\d+)\)", text)})
    sizes = {k: int(v) for k, v in re.findall(r"NAV_STATIC_ASSERT\(sizeof\((\w+)\) == (\d+)", text)}
    offsets = {(s, f): int(v) for s, f, v in re.findall(r"NAV_STATIC_ASSERT\(offsetof\((\w+), (\w+)\) == (\d+)", text)}
    return macros, numbers, sizes, offsets


MACROS, NUMBERS, SIZES, OFFSETS = read_header(HEADER)
u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


class PoseEstimate(ctypes.Structure):
    """NavPoseEstimate of nav_msgs.h."""

    _fields_ = [
        ("layout_version", u32),
        ("mode", u32),
        ("seq", u64),
        ("t_ns", u64),
        ("publish_time_ns", u64),
        ("age_ns", u64),
        ("flags", u32),
        ("recompute_count", u32),
        ("consecutive_rejects", u32),
        ("reject_reason", u32),
        ("r", f64 * 9),
        ("q", f64 * 4),
        ("t", f64 * 3),
        ("orth_residual", f64),
        ("det_r", f64),
        ("latency_us", u32 * NUMBERS["NAV_STAGE_COUNT"]),
        ("model_id", u64),
        ("covariance", f64 * 6 * 6),
        ("refine_status", u32),
        ("refine_iterations", u32),
        ("depth_inliers", u32),
        ("edge_inliers", u32),
    ]

    @staticmethod
    def type_name():
        return MACROS["NAV_POSE_TYPE_NAME"]


def check_layout(struct, c_name):
    if ctypes.sizeof(struct) != SIZES[c_name]:
        sys.exit(f"{c_name}: ctypes size {ctypes.sizeof(struct)} != {SIZES[c_name]} in {HEADER}")
    for name, _ in struct._fields_:
        want = OFFSETS[(c_name, name)]
        got = getattr(struct, name).offset
        if got != want:
            sys.exit(f"{c_name}.{name}: ctypes offset {got} != {want} in {HEADER}")


MODES = {NUMBERS[k]: k[len("NAV_MODE_"):] for k in NUMBERS if k.startswith("NAV_MODE_")}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prefix", default=os.environ.get("NAV_IOX_PREFIX", ""), help="iceoryx2 prefix of the node")
    p.add_argument("--count", type=int, default=0, help="exit after this many poses (0: run until Ctrl-C)")
    p.add_argument("--timeout-s", type=float, default=0.0, help="give up after this long (0: never)")
    a = p.parse_args()
    check_layout(PoseEstimate, "NavPoseEstimate")

    cfg = iox2.config.default()
    if a.prefix:
        cfg.global_cfg.prefix = iox2.FileName.new(a.prefix)
    node = iox2.NodeBuilder.new().config(cfg).create(iox2.ServiceType.Ipc)
    name = iox2.ServiceName.new(MACROS["NAV_POSE_SERVICE"])
    start = time.monotonic()
    expired = lambda: a.timeout_s > 0 and time.monotonic() - start > a.timeout_s
    # open, never create: the node creates its services with the contract's settings
    while True:
        try:
            service = node.service_builder(name).publish_subscribe(PoseEstimate).open()
            event = node.service_builder(name).event().open()
            break
        except (iox2.PublishSubscribeOpenError, iox2.EventOpenError):
            if expired():
                sys.exit(f"no {MACROS['NAV_POSE_SERVICE']} service (is nav-node running with prefix {a.prefix!r}?)")
            time.sleep(0.1)
    subscriber = service.subscriber_builder().create()
    listener = event.listener_builder().create()
    print(f"subscribed to {MACROS['NAV_POSE_SERVICE']} ({PoseEstimate.type_name()})", flush=True)
    received = 0
    while a.count == 0 or received < a.count:
        if expired():
            sys.exit(f"timed out after {received} poses")
        listener.timed_wait(iox2.Duration.from_millis(100))
        while True:
            sample = subscriber.receive()
            if sample is None:
                break
            pose = sample.payload().contents
            if pose.layout_version != NUMBERS["NAV_LAYOUT_VERSION"]:
                print(f"skipping a pose of layout version {pose.layout_version}", file=sys.stderr)
                continue
            valid = "valid" if pose.flags & NUMBERS["NAV_POSE_FLAG_VALID"] else "invalid"
            if pose.flags & NUMBERS["NAV_POSE_FLAG_REFINED"]:
                valid += " refined"
            print(
                f"pose seq={pose.seq} t_ns={pose.t_ns} mode={MODES.get(pose.mode, pose.mode)} {valid} "
                f"t=({pose.t[0]:.3f}, {pose.t[1]:.3f}, {pose.t[2]:.3f}) m "
                f"q=({pose.q[0]:.4f}, {pose.q[1]:.4f}, {pose.q[2]:.4f}, {pose.q[3]:.4f}) "
                f"sigma_t_z={pose.covariance[5][5] ** 0.5:.4f} m "
                f"latency={pose.latency_us[NUMBERS['NAV_STAGE_TOTAL']]} us",
                flush=True,
            )
            received += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
