#!/usr/bin/env python3
"""Bitwise before/after check of a behaviour-preserving change (issue 17, the restructure).

Runs the same cases with two spreadsense binaries and compares what they produce, byte for
byte after dropping what is measured rather than computed (wall and CPU times, rates, dates,
paths): metrics, series and final states of spreading-smoke, spreading-quick at 1 and 2 threads,
a 3 000-particle bed poured (generation) and a 3 150-particle bed relaxed from a LAMMPS data
file (the bench's path), each with Hertz-Mindlin and the full kernel, at 1 and 2 threads, and the reports of one campaign per
design and of two calibrations. The base binary's outputs are cached per base commit, so a
second check runs only the new binary.

Usage: tests/bitwise/check.py --base-bin OLD --new-bin NEW --work DIR [--base-cache DIR]
                              [--only SUBSTRING ...] [--list]
Exits 0 when every artefact is identical, 1 otherwise (the first differences are printed).
"""
import argparse
import glob
import json
import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CASES = os.path.join(HERE, "cases")

# Keys whose values are measured, not computed: dropped before comparing. Everything else
# (metrics, series, counts, dt, steps, kernel, simulated times) must match exactly.
VOLATILE = {
    "cpu_time_s", "wall_time_s", "phases_s", "particle_steps_per_s", "elapsed_s", "eta_s",
    "created_at", "started_at", "finished_at", "updated_at", "submitted_at", "ended_at",
    "duration_s", "run_time_s", "worker_pid", "pid", "host", "db", "database", "out_dir",
    "work_dir", "attempts_log", "cpu_s", "wall_s", "timing",
}


def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k not in VOLATILE}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v


def canonical(text):
    """JSON text -> canonical text (sorted keys, volatile keys dropped, floats by repr)."""
    return json.dumps(strip(json.loads(text)), sort_keys=True, indent=1) + "\n"


# Threads sleep rather than spin at barriers: on a loaded machine a spinning team member
# starves its partner. This changes timing only, never results.
ENV = dict(os.environ, OMP_WAIT_POLICY="passive")


def run(cmd, cwd=None, env=None):
    env = env or ENV
    t0 = time.time()
    p = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p.returncode, p.stdout, p.stderr, time.time() - t0


def scene_of(exe, preset, overrides):
    s = json.loads(subprocess.check_output([exe, "scene", "--preset", preset]))
    s.update(overrides)
    return s


# ---- the cases: each returns {artefact name: text} --------------------------------------------

def simulate(exe, work, scene, threads):
    """`sim` of one scene; its exit code and every file it wrote are the artefacts."""
    os.makedirs(work, exist_ok=True)
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(scene, f, indent=1)
    out = os.path.join(work, "out")
    shutil.rmtree(out, ignore_errors=True)
    rc, so, se, wall = run([exe, "sim", path, "--out", out, "--threads", str(threads), "--quiet"])
    arts = {"exit": "%d\n" % rc}
    for f in sorted(os.listdir(out)) if os.path.isdir(out) else []:
        with open(os.path.join(out, f), "rb") as fh:
            data = fh.read()
        arts[f] = canonical(data) if f.endswith(".json") else data.decode("latin-1")
    return arts, wall, se


def sim_case(preset, overrides, threads):
    return lambda exe, work: simulate(exe, work, scene_of(exe, preset, overrides), threads)


def campaign_case(spec):
    def go(exe, work):
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        db = os.path.join(work, "c.sqlite")
        rc, so, se, wall = run([exe, "campaign", "run", spec, "--db", db, "--workers", "2", "--json"])
        arts = {"run-exit": "%d\n" % rc}
        rc2, rep, se2, _ = run([exe, "campaign", "report", "--db", db, "1", "--json"])
        arts["report-exit"] = "%d\n" % rc2
        arts["report.json"] = canonical(rep) if rc2 == 0 else rep
        return arts, wall, se + se2
    return go


def calibration_case(spec):
    def go(exe, work):
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        db = os.path.join(work, "c.sqlite")
        rc, so, se, wall = run([exe, "calibrate", spec, "--db", db, "--workers", "2", "--json"])
        arts = {"run-exit": "%d\n" % rc}
        rc2, rep, se2, _ = run([exe, "calibrate", "show", "--db", db, "1", "--json"])
        arts["show-exit"] = "%d\n" % rc2
        arts["show.json"] = canonical(rep) if rc2 == 0 else rep
        return arts, wall, se + se2
    return go


BED = {"particles": 3000, "box_um": [300.0, 300.0, 600.0], "settle_time_s": 0.0015, "seed": 3}
# The relax cases start from a lattice bed in contact (written by lattice_bed(), the same file
# for both binaries): 15 x 15 x 14 spheres 19-20 um on a 19.9 um grid, jittered (most neighbours overlap).
LATTICE = {"n": [15, 15, 14], "spacing_um": 19.9, "d_um": [19.0, 20.0], "seed": 5}
ADHESIVE = {"contact": {t: {"restitution": 0.6, "rolling_friction": 0.05, "sliding_friction": 0.7,
                            "surface_energy": 0.5e-3 if t == "po/po" else 0.0}
                        for t in ("po/po", "po/pl", "po/bl")}}
RELAX = {"steps": 3000, "box_um": [298.5, 298.5, 600.0]}  # the lattice bed's box


def lattice_bed(path):
    """A LAMMPS data file (atom_style sphere, SI) of LATTICE; deterministic (Python's MT19937)."""
    import random
    rnd = random.Random(LATTICE["seed"])
    nx, ny, nz = LATTICE["n"]
    a = LATTICE["spacing_um"] * 1e-6
    lo, hi = LATTICE["d_um"]
    atoms = []
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                d = (lo + (hi - lo) * rnd.random()) * 1e-6
                jx, jy = (rnd.random() - 0.5) * 1e-6, (rnd.random() - 0.5) * 1e-6
                atoms.append((d, (i + 0.5) * a + jx, (j + 0.5) * a + jy, 0.5 * hi * 1e-6 + k * a))
    with open(path, "w") as f:
        f.write("bitwise check lattice bed\n\n%d atoms\n1 atom types\n\n" % len(atoms))
        f.write("0 %.17g xlo xhi\n0 %.17g ylo yhi\n0 %.17g zlo zhi\n" % (nx * a, ny * a, 600e-6))
        f.write("\nAtoms # sphere\n\n")
        for n, (d, x, y, z) in enumerate(atoms):
            f.write("%d 1 %.17g 7900 %.17g %.17g %.17g 0 0 0\n" % (n + 1, d, x, y, z))


def cases():
    c = [
        ("spreading-smoke-t1", sim_case("spreading-smoke", {}, 1)),
        ("spreading-quick-t1", sim_case("spreading-quick", {}, 1)),
        ("spreading-quick-t2", sim_case("spreading-quick", {}, 2)),
        ("bed-pour-t1", sim_case("packing", BED, 1)),
        ("bed-pour-t2", sim_case("packing", BED, 2)),
        ("bed-pour-full-t2", sim_case("packing", dict(BED, **ADHESIVE), 2)),
        ("bed-pour-general-t1", sim_case("packing", dict(BED, kernel="general", settle_time_s=0.0005), 1)),
    ]
    # The bench's relax path: a bed read from a LAMMPS data file.
    for name, extra, t in [("bed-relax-t1", {}, 1), ("bed-relax-t2", {}, 2),
                           ("bed-relax-full-t1", ADHESIVE, 1), ("bed-relax-full-t2", ADHESIVE, 2)]:
        ov = dict(RELAX, **extra)
        c.append((name, relax_scene(ov, t)))
    for spec in sorted(glob.glob(os.path.join(CASES, "*.json"))):
        name = os.path.splitext(os.path.basename(spec))[0]
        if name.startswith("calib-"):
            c.append(("calibration-" + name[6:], calibration_case(spec)))
        else:
            c.append(("campaign-" + name, campaign_case(spec)))
    return c


def relax_scene(overrides, threads):
    def go(exe, work):
        os.makedirs(work, exist_ok=True)
        data = os.path.join(work, "..", "lattice-bed.data")
        if not os.path.isfile(data):
            lattice_bed(data)
        base = scene_of(exe, "packing", {})
        for k in ("particles", "diameter_um", "settle_time_s"):
            base.pop(k, None)
        base.update(overrides)
        base["initial_state"] = {"lammps_data": os.path.abspath(data)}
        return simulate(exe, work, base, threads)
    return go


# ---- driver ------------------------------------------------------------------------------------

def produce(exe, root, selected, cache):
    """Runs the selected cases with exe; artefacts are kept in root/<case>/artefacts/.

    With cache, complete artefacts are reused, and new ones are run in a folder of this process
    and renamed into place, so that checks running at once can share one base cache."""
    result = {}
    scratch = os.path.join(root, ".run-%d" % os.getpid()) if cache else root
    for name, fn in selected:
        adir = os.path.join(root, name, "artefacts")
        if cache and os.path.isfile(os.path.join(adir, ".complete")):
            result[name] = read_artefacts(adir)
            print("  %-28s cached" % name, flush=True)
            continue
        arts, wall, err = fn(exe, os.path.join(scratch, name))
        tmp = os.path.join(scratch, name + ".artefacts")
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        for f, text in arts.items():
            with open(os.path.join(tmp, f), "w", encoding="latin-1") as fh:
                fh.write(text)
        open(os.path.join(tmp, ".complete"), "w").close()
        os.makedirs(os.path.join(root, name), exist_ok=True)
        # A run stopped from outside (a signal, or the cancelled status 4) is never cached.
        stopped = any(k.endswith("exit") and (v.strip() == "4" or v.strip().startswith("-")) for k, v in arts.items())
        if cache and stopped:
            print("  %-28s stopped from outside: not cached" % name, flush=True)
        elif not cache:
            shutil.rmtree(adir, ignore_errors=True)
        if not (cache and stopped):
            try:
                os.rename(tmp, adir)
            except OSError:  # another check cached it first: the same binary gives the same bytes
                pass
        result[name] = arts
        bad = [k for k in arts if k.endswith("exit") and arts[k].strip() not in ("0",)]
        print("  %-28s %6.1f s%s" % (name, wall, ("  (exit " + ", ".join(arts[k].strip() for k in bad) + ")") if bad else ""),
              flush=True)
        if bad and err.strip():
            print("    stderr: " + err.strip().splitlines()[-1][:300], flush=True)
    if cache:
        shutil.rmtree(scratch, ignore_errors=True)
    return result


def read_artefacts(adir):
    arts = {}
    for f in sorted(os.listdir(adir)):
        if f != ".complete":
            with open(os.path.join(adir, f), encoding="latin-1") as fh:
                arts[f] = fh.read()
    return arts


def first_difference(a, b):
    la, lb = a.splitlines(), b.splitlines()
    for i, (x, y) in enumerate(zip(la, lb)):
        if x != y:
            return "line %d:\n      base: %s\n      new:  %s" % (i + 1, x[:200], y[:200])
    return "lengths differ: %d vs %d lines" % (len(la), len(lb))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base-bin")
    ap.add_argument("--new-bin")
    ap.add_argument("--work", default="build/bitwise")
    ap.add_argument("--base-cache", help="folder of the base binary's outputs (reused when complete)")
    ap.add_argument("--only", nargs="*", default=[], help="run the cases whose names contain one of these")
    ap.add_argument("--list", action="store_true")
    a = ap.parse_args()
    selected = [(n, f) for n, f in cases() if not a.only or any(s in n for s in a.only)]
    if a.list:
        print("\n".join(n for n, _ in selected))
        return 0
    if not a.base_bin or not a.new_bin:
        ap.error("--base-bin and --new-bin are required")
    base_root = os.path.abspath(a.base_cache or os.path.join(a.work, "base"))
    new_root = os.path.abspath(os.path.join(a.work, "new"))
    shutil.rmtree(new_root, ignore_errors=True)
    print("== base: %s" % a.base_bin, flush=True)
    base = produce(os.path.abspath(a.base_bin), base_root, selected, cache=True)
    print("== new:  %s" % a.new_bin, flush=True)
    new = produce(os.path.abspath(a.new_bin), new_root, selected, cache=False)
    failures = 0
    compared = 0
    for name, _ in selected:
        keys = sorted(set(base[name]) | set(new[name]))
        for k in keys:
            compared += 1
            if base[name].get(k) != new[name].get(k):
                failures += 1
                if k not in base[name] or k not in new[name]:
                    print("DIFF %s/%s: only in %s" % (name, k, "new" if k in new[name] else "base"))
                else:
                    print("DIFF %s/%s: %s" % (name, k, first_difference(base[name][k], new[name][k])))
    print("== %d of %d artefacts identical in %d cases" % (compared - failures, compared, len(selected)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
