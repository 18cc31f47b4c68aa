#!/usr/bin/env python3
"""predrecon-fleet: K simulated drones, each flying its own mission, against one ground station.

Starts one `predrecon-server` (both services, on a free loopback port) unless --server names a
running one, then K `predrecon-fly` clients at once, each with its own drone id, building and
output folder, all calling that server. While they fly it prints, every --progress_period_s, how
many are still flying and each one's last progress line. When all have ended it writes

  OUT/fleet.md     the fleet summary and one row per drone (Markdown)
  OUT/fleet.json   the same figures (JSON)
  OUT/drone-N/     each drone's own outputs (report.json, images, ...) and fly.log
  OUT/server.log   the server's output, when this tool started it

Per drone: the building, whether the mission completed and why it stopped, path, flight time,
images, coverage, collisions, failed planning cycles and the Plan / Predict latencies the client
measured and the share of its plans the planner served from its per-drone map cache. For the fleet: missions completed, the wall time, and (for a server this tool started)
the capacity used: the server's CPU time over the wall time and the machine's cores, and its peak
resident memory.

Exit status: 0 when every mission completed with no collision, 3 when some did not complete or
collided, 1 when a drone or the server failed to run (no report), 2 on bad usage.

  predrecon-fleet --drones=3 --scenes=box_house,village_house --out=out/fleet -- --max_flight_time_s=120

Arguments after `--` go to every predrecon-fly (e.g. --max_flight_time_s, --image_width).
"""

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
# Filled in by CMake when the build copies this script to bin/predrecon-fleet.
VERSION = "@PROJECT_VERSION@ (git @PREDRECON_GIT_REV@)"
if "@" in VERSION:
    VERSION = "unknown (git unknown)"


def default_bin(name):
    """The sibling binary when this script is installed in bin/, else the build tree's."""
    for d in (HERE, os.path.join(HERE, "..", "..", "build", "bin")):
        p = os.path.join(d, name)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return os.path.normpath(p)
    return name


def default_weights():
    """The shipped SPM weights: models/ in the working folder or in the checkout this runs from."""
    for p in ("models/spm.weights", os.path.join(HERE, "..", "..", "models", "spm.weights")):
        if os.path.isfile(p):
            return os.path.normpath(p)
    return ""


def parse_args(argv):
    if "--" in argv:
        i = argv.index("--")
        argv, fly_extra = argv[:i], argv[i + 1:]
    else:
        fly_extra = []
    p = argparse.ArgumentParser(
        prog="predrecon-fleet", formatter_class=argparse.RawDescriptionHelpFormatter,
        usage="predrecon-fleet [--drones=K] [--scenes=A,B] [--out=DIR] [--server=ADDR] [-- FLY_ARGS...]",
        description=__doc__.split("\n\n", 1)[1] + "\nFlags from tools/fleet/fleet.py:")
    p.add_argument("--version", action="version", version="predrecon-fleet " + VERSION)
    p.add_argument("--drones", type=int, default=3, help="how many drones fly at once (default 3)")
    p.add_argument("--scenes", default="box_house",
                   help="comma-separated scenes or meshes; drone i flies scenes[i %% len] (default box_house)")
    p.add_argument("--out", default="out/fleet", help="output folder (default out/fleet)")
    p.add_argument("--server", default="",
                   help="address of a running predrecon-server (HOST:PORT); empty: start one on loopback")
    p.add_argument("--server_args", default="",
                   help="extra arguments for the predrecon-server this tool starts (space-separated)")
    p.add_argument("--spm_weights", default=default_weights(),
                   help="SPM weights for the server this tool starts (default: the shipped models/spm.weights; "
                        "'none': no SPM, the drones explore)")
    p.add_argument("--server_bin", default=default_bin("predrecon-server"))
    p.add_argument("--fly_bin", default=default_bin("predrecon-fly"))
    p.add_argument("--drone_prefix", default="drone-", help="drone ids are PREFIX1 .. PREFIXK")
    p.add_argument("--progress_period_s", type=float, default=10.0, help="progress every this many seconds (0: none)")
    p.add_argument("--timeout_s", type=float, default=3600.0,
                   help="wall-clock limit for the whole fleet; drones still flying then are stopped (SIGTERM)")
    a = p.parse_args(argv)
    if a.drones < 1 or a.drones > 64:
        p.error("--drones: must be in [1, 64], got %d" % a.drones)
    a.scene_list = [s for s in a.scenes.split(",") if s]
    if not a.scene_list:
        p.error("--scenes: give at least one scene")
    if a.timeout_s <= 0:
        p.error("--timeout_s: must be > 0")
    for flag, path in (("--fly_bin", a.fly_bin), ("--server_bin", a.server_bin if not a.server else None)):
        if path is not None and not (os.path.isfile(path) and os.access(path, os.X_OK)):
            p.error("%s: %s is not an executable (build first: make build)" % (flag, path))
    if not a.server and a.spm_weights not in ("", "none") and not os.path.isfile(a.spm_weights):
        p.error("--spm_weights: %s is not a file" % a.spm_weights)
    if not a.server and a.spm_weights == "":
        p.error("--spm_weights: no models/spm.weights found; name the weights, or 'none' to fly without an SPM")
    a.fly_extra = fly_extra
    return a


class Server:
    """A predrecon-server this tool started: its address, CPU time and peak memory."""

    def __init__(self, binary, weights, extra, log_path):
        self.log = open(log_path, "w")
        args = [binary, "--listen=127.0.0.1:0", "--services=spm,planner"]
        if weights != "none":
            args.append("--spm_weights=" + weights)
        args += [x for x in extra.split() if x]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.address = None
        deadline = time.time() + 60
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()
            m = re.search(r"listening on (\S+)", line)
            if m:
                self.address = m.group(1)
                break
            if time.time() > deadline:
                break
        if self.address is None:
            self.proc.kill()
            raise RuntimeError("predrecon-server did not start (see %s)" % log_path)
        threading.Thread(target=self._drain, daemon=True).start()
        self.start = time.time()

    def _drain(self):
        for line in self.proc.stdout:
            self.log.write(line)
            self.log.flush()

    def usage(self):
        """(CPU seconds, peak RSS MB) of the server so far, from /proc."""
        try:
            with open("/proc/%d/stat" % self.proc.pid) as f:
                fields = f.read().rsplit(")", 1)[1].split()
            ticks = os.sysconf("SC_CLK_TCK")
            cpu = (int(fields[11]) + int(fields[12])) / ticks  # utime + stime
            rss = None
            with open("/proc/%d/status" % self.proc.pid) as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        rss = int(line.split()[1]) / 1024.0
            return cpu, rss
        except (OSError, IndexError, ValueError):
            return None, None

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


class Drone:
    def __init__(self, index, args, address):
        self.index = index
        self.id = "%s%d" % (args.drone_prefix, index + 1)
        self.scene = args.scene_list[index % len(args.scene_list)]
        self.out = os.path.join(args.out, self.id)
        os.makedirs(self.out, exist_ok=True)
        self.log_path = os.path.join(self.out, "fly.log")
        cmd = [args.fly_bin, "--scene=" + self.scene, "--out=" + self.out, "--drone_id=" + self.id,
               "--planner=" + address, "--spm=" + address] + args.fly_extra
        self.log = open(self.log_path, "w")
        self.start = time.time()
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT)
        self.end = None

    def last_line(self):
        try:
            with open(self.log_path, "rb") as f:
                f.seek(0, os.SEEK_END)
                f.seek(max(0, f.tell() - 4096))
                lines = [l for l in f.read().decode("utf-8", "replace").splitlines() if l.strip()]
            return lines[-1][:120] if lines else ""
        except OSError:
            return ""

    def report(self):
        try:
            with open(os.path.join(self.out, "report.json")) as f:
                return json.load(f)
        except (OSError, ValueError):
            return None


def latency(report, key):
    m = (report or {}).get("compute_ms", {}).get(key) or {}
    return {k: m.get(k) for k in ("count", "p50", "p95", "max")} if m else None


def cache_hit_rate(report):
    """Share of the drone's plans served from the planner's per-drone cache (updated or reused)."""
    c = (report or {}).get("planner_map_cache") or {}
    hits = c.get("updated", 0) + c.get("reused", 0)
    total = hits + c.get("miss", 0)
    return None if total == 0 else hits / total


def short(text, n=60):
    """A stop reason cut to fit a table cell (fleet.json keeps it whole)."""
    text = (text or "").replace("|", "/")
    return text if len(text) <= n else text[:n - 1] + "…"


def fmt(v, spec="{:.1f}"):
    return "–" if v is None else spec.format(v)


def main(argv):
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    server = None
    address = args.server
    if not address:
        server = Server(args.server_bin, args.spm_weights, args.server_args, os.path.join(args.out, "server.log"))
        address = server.address
    print("[fleet] %d drone(s) against %s%s; outputs in %s" %
          (args.drones, address, " (started here)" if server else "", args.out), flush=True)
    t0 = time.time()
    drones = [Drone(i, args, address) for i in range(args.drones)]
    timed_out = False
    last_progress = t0
    while any(d.proc.poll() is None for d in drones):
        time.sleep(0.5)
        now = time.time()
        for d in drones:
            if d.end is None and d.proc.poll() is not None:
                d.end = now
                print("[fleet] %s (%s) ended after %.0f s, exit %d" % (d.id, d.scene, now - d.start, d.proc.returncode),
                      flush=True)
        if now - t0 > args.timeout_s:
            timed_out = True
            print("[fleet] wall-clock limit of %.0f s: stopping the drones still flying" % args.timeout_s, flush=True)
            for d in drones:
                if d.proc.poll() is None:
                    d.proc.send_signal(signal.SIGTERM)
            for d in drones:
                try:
                    d.proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    d.proc.kill()
            break
        if args.progress_period_s > 0 and now - last_progress >= args.progress_period_s:
            last_progress = now
            flying = [d for d in drones if d.proc.poll() is None]
            print("[fleet] %.0f s: %d of %d flying" % (now - t0, len(flying), len(drones)), flush=True)
            for d in flying:
                print("[fleet]   %s: %s" % (d.id, d.last_line()), flush=True)
    wall = time.time() - t0
    for d in drones:
        if d.end is None:
            d.end = time.time()
        d.log.close()
    cpu, rss = server.usage() if server else (None, None)
    if server:
        server.stop()

    rows = []
    for d in drones:
        r = d.report()
        rows.append({
            "drone_id": d.id, "scene": d.scene, "exit_code": d.proc.returncode, "report": r is not None,
            "completed": bool(r and r.get("completed")), "stop_reason": (r or {}).get("stop_reason", "no report"),
            "path_length_m": (r or {}).get("path_length_m"), "flight_time_s": (r or {}).get("flight_time_s"),
            "images": (r or {}).get("images"), "coverage": (r or {}).get("coverage"),
            "collisions": (r or {}).get("collisions"), "failed_cycles": (r or {}).get("failed_cycles"),
            "planning_cycles": (r or {}).get("planning_cycles"), "planner_outages": (r or {}).get("planner_outages"),
            "plan_rpc_ms": latency(r, "plan_rpc"), "predict_rpc_ms": latency(r, "spm_rpc"),
            "planner_map_cache": (r or {}).get("planner_map_cache"), "cache_hit_rate": cache_hit_rate(r),
            "wall_s": round(d.end - d.start, 1), "out": d.out,
        })
    cores = os.cpu_count() or 1
    fleet = {
        "drones": len(drones), "server": address, "server_started_here": server is not None,
        "missions_completed": sum(1 for r in rows if r["completed"]),
        "missions_with_collisions": sum(1 for r in rows if (r["collisions"] or 0) > 0),
        "reports_missing": sum(1 for r in rows if not r["report"]),
        "wall_s": round(wall, 1), "timed_out": timed_out, "machine_cores": cores,
        "server_cpu_s": None if cpu is None else round(cpu, 1),
        "server_cpu_share": None if cpu is None else round(cpu / (wall * cores), 3),
        "server_peak_rss_mb": None if rss is None else round(rss, 1),
    }
    with open(os.path.join(args.out, "fleet.json"), "w") as f:
        json.dump({"fleet": fleet, "per_drone": rows}, f, indent=2)
        f.write("\n")

    md = ["# Fleet run", "",
          "%d drone(s) against one predrecon-server (%s), %.0f s wall: **%d of %d missions completed**, "
          "%d with collisions, %d without a report%s." % (
              fleet["drones"], address, wall, fleet["missions_completed"], fleet["drones"],
              fleet["missions_with_collisions"], fleet["reports_missing"], "; stopped at the wall-clock limit" if timed_out else ""),
          ""]
    if cpu is not None:
        md += ["Server: %.1f CPU s over %.0f s wall on %d cores = %.0f %% of the machine; peak RSS %s MB." % (
            cpu, wall, cores, 100.0 * fleet["server_cpu_share"], fmt(rss, "{:.0f}")), ""]
    md += ["| drone | scene | completed | stop | path m | flight s | images | coverage % | collisions | failed cycles "
           "| Plan p50 / p95 / max ms | Predict p50 / p95 ms | cache hits % | wall s |",
           "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        pl, pr = r["plan_rpc_ms"] or {}, r["predict_rpc_ms"] or {}
        md.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s / %s / %s | %s / %s | %s | %s |" % (
            r["drone_id"], r["scene"], "yes" if r["completed"] else "no", short(r["stop_reason"]),
            fmt(r["path_length_m"]), fmt(r["flight_time_s"]), fmt(r["images"], "{}"),
            fmt(None if r["coverage"] is None else 100 * r["coverage"]), fmt(r["collisions"], "{}"),
            fmt(r["failed_cycles"], "{}"), fmt(pl.get("p50")), fmt(pl.get("p95")), fmt(pl.get("max")),
            fmt(pr.get("p50")), fmt(pr.get("p95")),
            fmt(None if r["cache_hit_rate"] is None else 100 * r["cache_hit_rate"], "{:.0f}"), fmt(r["wall_s"])))
    with open(os.path.join(args.out, "fleet.md"), "w") as f:
        f.write("\n".join(md) + "\n")
    print("\n".join(md), flush=True)

    if fleet["reports_missing"]:
        return 1
    if fleet["missions_completed"] < fleet["drones"] or fleet["missions_with_collisions"]:
        return 3
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except RuntimeError as e:
        print("predrecon-fleet: error: %s" % e, file=sys.stderr)
        sys.exit(1)
