#!/usr/bin/env python3
"""What checkpoints cost (issue 19): size per particle, time to write and to read one, and the
overhead of the default interval on a long spreading run.

  python3 experiments/checkpoint/costs.py BUILD/spreadsense smoke
      spreading-smoke checkpointed every 3000 steps (about 20 checkpoints), then resumed from
      its newest checkpoint: mean write time (collecting the state, writing, fsync, rename),
      read time (reading, checking, restoring), bytes per particle.
  python3 experiments/checkpoint/costs.py BUILD/spreadsense plate [--plate-mm 3]
      spreading-standard's physics on a plate of PLATE mm (supply as long), checkpointed at the
      default interval (`--checkpoint` with no interval: every 300 s for a run estimated over
      10 minutes): the share of the run's wall time spent on checkpoints. About 25 CPU-minutes
      at 3 mm. Stopped by SIGTERM, the run writes a last checkpoint and its result (status
      cancelled) still holds the figures of the time it ran (`--report-only` reports them);
      started again, it resumes from its own checkpoint (the figures are then those of the
      last segment; the script says so).

Every figure comes from the run's own timings.checkpoints (engine/scenes/run_checkpoints.hpp).
Results: experiments/checkpoint/results/{smoke,plate-<mm>mm}.json and a line on stdout.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def run(cmd, **kw):
    print("+ " + " ".join(cmd), file=sys.stderr, flush=True)
    return subprocess.run(cmd, check=True, **kw)


def scene(binary, preset):
    out = subprocess.run([binary, "scene", "--preset", preset], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def result(out_dir):
    with open(os.path.join(out_dir, "result.json")) as f:
        return json.load(f)


def smoke(args):
    work = os.path.join(args.work, "smoke")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(scene(args.binary, "spreading-smoke"), f)
    ck = os.path.join(work, "ck")
    run([args.binary, "sim", path, "--out", os.path.join(work, "run"), "--quiet",
         "--threads", str(args.threads), "--checkpoint", ck, "--checkpoint-every-steps", "3000"],
        stdout=subprocess.DEVNULL)
    first = result(os.path.join(work, "run"))["timings"]
    # The finished run left its newest two checkpoints: a second start resumes from the newest
    # and runs the few steps after it.
    run([args.binary, "sim", path, "--out", os.path.join(work, "resumed"), "--quiet",
         "--threads", str(args.threads), "--checkpoint", ck], stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    second = result(os.path.join(work, "resumed"))["timings"]
    c, r = first["checkpoints"], second["checkpoints"]
    # Size per particle on a bed whose particle count does not change (spreading removes the
    # powder that leaves the plate, so its last checkpoints hold few particles).
    bed = scene(args.binary, "packing")
    bed["steps"] = 4000
    bed_path = os.path.join(work, "bed.json")
    with open(bed_path, "w") as f:
        json.dump(bed, f)
    run([args.binary, "sim", bed_path, "--out", os.path.join(work, "bed"), "--quiet",
         "--checkpoint", os.path.join(work, "bed-ck"), "--checkpoint-every-steps", "1000"],
        stdout=subprocess.DEVNULL)
    bed_bytes = result(os.path.join(work, "bed"))["timings"]["checkpoints"]["last_bytes"]
    out = {"scene": "spreading-smoke", "threads": args.threads,
           "particles": first["particles"], "checkpoints_written": c["written"],
           "write_ms_mean": 1e3 * c["write_s"] / c["written"], "read_ms": 1e3 * r["read_s"],
           "resumed_from_step": r["resumed_from_step"], "run_wall_s": first["wall_time_s"],
           "bed_particles": bed["particles"], "bed_payload_bytes": bed_bytes,
           "bytes_per_particle": bed_bytes / bed["particles"]}
    print("spreading-smoke (%d particles at the start): %d checkpoints, write %.1f ms mean, read "
          "%.1f ms; packing bed: %d B for %d particles, %.0f B per particle" %
          (first["particles"], c["written"], out["write_ms_mean"], out["read_ms"], bed_bytes,
           bed["particles"], out["bytes_per_particle"]))
    return out


def plate(args):
    mm = args.plate_mm
    work = os.path.join(args.work, "plate-%gmm" % mm)
    os.makedirs(work, exist_ok=True)
    s = scene(args.binary, "spreading-standard")
    s["spreading_length_mm"] = mm
    s["supply_length_mm"] = mm
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(s, f)
    est = json.loads(subprocess.run([args.binary, "scene", "--file", path, "--estimate"],
                                    check=True, capture_output=True, text=True).stdout)
    print("plate %g mm: %d particles, estimated %.0f s at one core" %
          (mm, est["particles"], est["wall_time_s"]), file=sys.stderr, flush=True)
    if not args.report_only:
        # Exit 4: stopped by SIGTERM (after a last checkpoint); its result still has the figures.
        cmd = [args.binary, "sim", path, "--out", os.path.join(work, "run"), "--quiet",
               "--threads", str(args.threads), "--checkpoint", os.path.join(work, "ck")]
        print("+ " + " ".join(cmd), file=sys.stderr, flush=True)
        rc = subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode
        if rc not in (0, 4):
            sys.exit("the plate run failed (exit %d)" % rc)
    res = result(os.path.join(work, "run"))
    t = res["timings"]
    c = t["checkpoints"]
    out = {"plate_mm": mm, "threads": args.threads, "status": res["status"],
           "cpu_time_s": t.get("cpu_time_s"), "steps": t.get("steps"), "particles": t["particles"],
           "estimated_wall_s": est["wall_time_s"], "wall_time_s": t["wall_time_s"],
           "checkpoint_every_s": c["every_s"], "checkpoints_written": c["written"],
           "checkpoint_write_s": c["write_s"], "last_bytes": c["last_bytes"],
           "overhead_percent": 100.0 * c["write_s"] / t["wall_time_s"],
           "write_ms_mean": 1e3 * c["write_s"] / max(1, c["written"]),
           "bytes_per_particle": c["last_bytes"] / t["particles"],
           "resumed_from_step": c["resumed_from_step"]}
    print("plate %g mm (%s): %d checkpoints every %g s took %.3f s of %.0f s wall (%.4f %%)%s" %
          (mm, res["status"], c["written"], c["every_s"], c["write_s"], t["wall_time_s"],
           out["overhead_percent"],
           "" if c["resumed_from_step"] is None else
           " (last segment only: resumed from step %d)" % c["resumed_from_step"]))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("binary")
    ap.add_argument("what", choices=["smoke", "plate"])
    ap.add_argument("--plate-mm", type=float, default=3.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--work", default=os.path.join(HERE, "work"))
    ap.add_argument("--report-only", action="store_true",
                    help="plate: report the run already in the work folder (e.g. one stopped by "
                         "SIGTERM) without running")
    args = ap.parse_args()
    out = smoke(args) if args.what == "smoke" else plate(args)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    name = "smoke" if args.what == "smoke" else "plate-%gmm" % args.plate_mm
    with open(os.path.join(HERE, "results", name + ".json"), "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
