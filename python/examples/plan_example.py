#!/usr/bin/env python3
"""Plans one recorded planning cycle again on a running predrecon-server.

Loads a recorded mission (predrecon-fly writes OUT/mission.prmission), takes
the PlanRequest of one cycle, sends it to Planner.Plan on the server and
prints the outcome beside the recorded one. The planner is deterministic, so a
server of the same build gives the same trajectory as the recording. When the
cycle's map was sent as a delta on an earlier snapshot (docs/api.md, "Deltas"),
the earlier requests it builds on are sent first, back to a whole map.

  PYTHONPATH=build/python python3 python/examples/plan_example.py \\
      --target=127.0.0.1:50051 --mission=out/mission/mission.prmission [--cycle=-1] [--deadline_s=60]

Exit status: 0 when Plan answered (any PlanStatus), 1 when the RPC failed,
2 on bad usage, 3 when the recording cannot be read.
"""

import argparse
import os
import sys


def _import_client():
    """Imports the generated package: from the path, else from beside this
    script (build/python/examples/.. or an installed share/.../examples/..)."""
    here = os.path.dirname(os.path.abspath(__file__))
    for candidate in (os.path.join(here, ".."),):
        if os.path.exists(os.path.join(candidate, "predrecon", "v1", "planner_pb2.py")):
            sys.path.insert(0, os.path.abspath(candidate))
    try:
        import grpc  # noqa: F401
    except ImportError:
        sys.exit("plan_example: the grpc module is missing (Debian: apt-get install python3-grpcio python3-protobuf)")
    from predrecon import recorded_mission
    from predrecon.v1 import planner_pb2, planner_pb2_grpc
    return recorded_mission, planner_pb2, planner_pb2_grpc


def _describe(response, planner_pb2):
    status = planner_pb2.PlanStatus.Name(response.status)
    t = response.trajectory
    return (f"status={status} complete={str(response.complete).lower()} "
            f"approximate={str(response.approximate).lower()} tour={len(response.global_tour)} "
            f"local_path={len(response.local_path)} trajectory: {len(t.control_points_m) // 3} control points, "
            f"{t.duration_s:.2f} s, {len(t.sample_yaws_rad)} samples")


def _base_chain(mission, index):
    """The indices of the cycles to send, oldest first, so that the planner
    holds the map the cycle's request stands for: a map sent as a delta
    (plan_request.map.base, docs/api.md "Deltas") applies to the snapshot its
    base names, itself maybe a delta; the chain ends at a whole map. Raises
    ValueError when a base is not in the recording."""
    chain = [index]
    i = index
    while mission.cycles[i].plan_request.map.HasField("base"):
        base = mission.cycles[i].plan_request.map.base
        j = next((k for k in range(i - 1, -1, -1)
                  if mission.cycles[k].HasField("plan_response")
                  and mission.cycles[k].plan_request.map.map_version == base.map_version
                  and mission.cycles[k].plan_request.map.payload_crc32 == base.payload_crc32), None)
        if j is None:
            raise ValueError(f"cycle {mission.cycles[i].cycle}'s map is a delta on map_version "
                             f"{base.map_version}, which the recording does not hold")
        chain.append(j)
        i = j
    return list(reversed(chain))


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", required=True, help="predrecon-server address, HOST:PORT")
    parser.add_argument("--mission", required=True, help="recorded mission file (.prmission)")
    parser.add_argument("--cycle", type=int, default=-1,
                        help="which recorded cycle to plan: its index in the file, negative from the end (default -1)")
    parser.add_argument("--deadline_s", type=float, default=60.0, help="deadline of the Plan call, seconds")
    args = parser.parse_args(argv)

    recorded_mission, planner_pb2, planner_pb2_grpc = _import_client()
    import grpc

    try:
        mission = recorded_mission.read(args.mission)
    except (OSError, recorded_mission.RecordedMissionError) as e:
        print(f"plan_example: {e}", file=sys.stderr)
        return 3
    h = mission.header
    print(f"mission {args.mission}: scene={h.scene} method={h.method} drone={h.drone_id} "
          f"writer={h.writer!r} cycles={len(mission.cycles)}")
    if not mission.cycles:
        print("plan_example: the recording has no planning cycles", file=sys.stderr)
        return 3
    if not -len(mission.cycles) <= args.cycle < len(mission.cycles):
        print(f"plan_example: --cycle={args.cycle} is outside the {len(mission.cycles)} recorded cycles",
              file=sys.stderr)
        return 2
    index = args.cycle % len(mission.cycles)
    cycle = mission.cycles[index]
    request = cycle.plan_request
    try:
        chain = _base_chain(mission, index)
    except ValueError as e:
        print(f"plan_example: {e}", file=sys.stderr)
        return 3

    # The server accepts 64 MiB messages by default (--max_receive_mb); so does this channel.
    limit = 64 * 1024 * 1024
    options = [("grpc.max_send_message_length", limit), ("grpc.max_receive_message_length", limit)]
    with grpc.insecure_channel(args.target, options=options) as channel:
        stub = planner_pb2_grpc.PlannerStub(channel)
        try:
            # Its map is a delta: first the requests whose maps it builds on,
            # under the same drone, so the planner holds its base.
            for k in chain[:-1]:
                earlier = mission.cycles[k]
                print(f"cycle {earlier.cycle} first: its map is the base of the next "
                      f"({'a delta' if earlier.plan_request.map.HasField('base') else 'the whole map'})")
                stub.Plan(earlier.plan_request, timeout=args.deadline_s, wait_for_ready=True)
            print(f"cycle {cycle.cycle} (t={cycle.time_s:.1f} s): PlanRequest of {request.ByteSize()} bytes "
                  f"to {args.target}")
            response = stub.Plan(request, timeout=args.deadline_s, wait_for_ready=True)
        except grpc.RpcError as e:
            print(f"plan_example: Plan failed: {e.code().name}: {e.details()}", file=sys.stderr)
            return 1
    print("response: " + _describe(response, planner_pb2))
    if response.message:
        print(f"  message: {response.message}")
    recorded = cycle.plan_response
    same = (response.status == recorded.status and
            list(response.trajectory.control_points_m) == list(recorded.trajectory.control_points_m) and
            list(response.global_tour) == list(recorded.global_tour))
    print("recorded: " + _describe(recorded, planner_pb2))
    print(f"same plan as recorded: {'yes' if same else 'no'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
