#!/usr/bin/env python3
"""Before/after throughput of the engine: callgrind instructions of ss::System::run* and
wall-time medians of the bench's relax path (a ~10k-sphere bed from a LAMMPS data file,
bench settings: dt 8e-9 s, skin 4 um, gravity 200 m/s^2), base and new binaries alternated.

Usage: experiments/bench/before_after.py BASE_BIN NEW_BIN [all|instr|wall]
Environment: REPEATS (5), STEPS (1000, wall), ISTEPS (200, callgrind), THREADS (1),
KINDS (comma list of relaxed-hm, relaxed-full, dense-hm, dense-full). Working files go to
build/bench/before_after/. Build a base binary from a commit with
`git worktree add /tmp/base <commit> && cmake -S /tmp/base -B /tmp/base/build -G Ninja
-DCMAKE_BUILD_TYPE=Release && cmake --build /tmp/base/build --target spreadsense`."""
import json, os, random, re, statistics, subprocess, sys
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.join(REPO, "build", "bench", "before_after")
os.makedirs(HERE, exist_ok=True)
BASE = sys.argv[1]; NEW = sys.argv[2]
MODE = sys.argv[3] if len(sys.argv) > 3 else "all"
REPEATS = int(os.environ.get("REPEATS", "5"))
STEPS = int(os.environ.get("STEPS", "1000"))
ISTEPS = int(os.environ.get("ISTEPS", "200"))

def lattice(path, n=(27, 27, 14), a=19.9e-6, d=(19.0, 20.0), seed=5, jitter=1e-6):
    rnd = random.Random(seed); atoms = []
    for k in range(n[2]):
        for j in range(n[1]):
            for i in range(n[0]):
                dd = (d[0] + (d[1] - d[0]) * rnd.random()) * 1e-6
                jx, jy = (rnd.random() - 0.5) * jitter, (rnd.random() - 0.5) * jitter
                atoms.append((dd, (i + .5) * a + jx, (j + .5) * a + jy, .5 * d[1] * 1e-6 + k * a))
    with open(path, "w") as f:
        f.write("perf lattice bed\n\n%d atoms\n1 atom types\n\n" % len(atoms))
        f.write("0 %.17g xlo xhi\n0 %.17g ylo yhi\n0 %.17g zlo zhi\n" % (n[0] * a, n[1] * a, 600e-6))
        f.write("\nAtoms # sphere\n\n")
        for q, (dd, x, y, z) in enumerate(atoms):
            f.write("%d 1 %.17g 7900 %.17g %.17g %.17g 0 0 0\n" % (q + 1, dd, x, y, z))
    return n[0] * a, n[1] * a

def contact(full):
    one = lambda g: {"surface_energy": g, "sliding_friction": 0.7,
                     "rolling_friction": 0.05 if full else 0.0, "restitution": 0.6}
    return {"po/po": one(0.5e-3 if full else 0.0), "po/pl": one(0.0), "po/bl": one(0.0)}

def scene(exe, data, box, steps, full):
    s = json.loads(subprocess.check_output([exe, "scene", "--preset", "packing"]))
    for k in ("particles", "diameter_um", "settle_time_s", "dt_fraction"):
        s.pop(k, None)
    s.update({"material": {"E_Pa": 2e8, "nu": 0.3, "rho_kg_m3": 7900.0}, "periodic": ["x", "y"],
              "seed": 1, "contact": contact(full), "dt_s": 8e-9, "gravity_m_s2": 200.0,
              "initial_state": {"lammps_data": data}, "box_um": [box[0] * 1e6, box[1] * 1e6, 900.0],
              "steps": steps, "skin_um": 4.0, "ke_threshold_J": 0.0})
    return s

def sim(exe, sc, tag, prefix=()):
    d = os.path.join(HERE, "runs", tag); os.makedirs(d, exist_ok=True)
    p = os.path.join(d, "scene.json"); json.dump(sc, open(p, "w"))
    subprocess.run(list(prefix) + [exe, "sim", p, "--out", d, "--threads", os.environ.get("THREADS", "1"), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return d

raw = os.path.join(HERE, "lattice10k.data")
box = lattice(raw)
# A dense bed: the same lattice 19.5 um apart, less jitter, so that most neighbours touch (coordination ~4).
dense = os.path.join(HERE, "lattice10k_dense.data")
dbox = lattice(dense, a=19.5e-6, jitter=0.2e-6)
bed = os.path.join(HERE, "runs", "relaxed", "final_state.data")
if not os.path.exists(bed):  # settle the lattice once with the base binary
    sim(BASE, scene(BASE, raw, box, 6000, False), "relaxed")
out = {}
BEDS = [("relaxed", bed, box), ("dense", dense, dbox)]
if MODE in ("all", "instr"):
    for bname, data, bx in BEDS:
        for full in (False, True):
            kind = "%s-%s" % (bname, "full" if full else "hm")
            for name, exe in (("base", BASE), ("new", NEW)):
                tag = "cg_%s_%s" % (name, kind)
                cg = os.path.join(HERE, tag + ".out")
                if not (name == "base" and os.path.exists(cg) and os.environ.get("REUSE_BASE")):
                  sim(exe, scene(exe, data, bx, ISTEPS, full), tag,
                      ["valgrind", "--tool=callgrind", "--toggle-collect=ss::System::run*", "--callgrind-out-file=" + cg])
                txt = open(cg).read()
                m = re.search(r"^summary:\s+(\d+)", txt, re.M) or re.search(r"^totals:\s+(\d+)", txt, re.M)
                out[tag] = int(m.group(1))
            b, n = out["cg_base_" + kind], out["cg_new_" + kind]
            print("instructions %s (%d steps): base %d new %d ratio new/base %.4f" % (kind, ISTEPS, b, n, n / b), flush=True)
if MODE in ("all", "wall"):
    for bname, data, bx in BEDS:
        for full in (False, True):
            kind = "%s-%s" % (bname, "full" if full else "hm")
            if os.environ.get("KINDS") and kind not in os.environ["KINDS"].split(","):
                continue
            rates = {"base": [], "new": []}
            for r in range(REPEATS):
                for name, exe in (("base", BASE), ("new", NEW)):
                    d = sim(exe, scene(exe, data, bx, STEPS, full), "wall_%s_%d" % (name, r))
                    rates[name].append(json.load(open(os.path.join(d, "result.json")))["timings"]["particle_steps_per_s"])
            mb, mn = statistics.median(rates["base"]), statistics.median(rates["new"])
            print("wall %s (%d x %d steps, alternated): base median %.4g new median %.4g psps, ratio new/base %.4f; base %s new %s" %
                  (kind, REPEATS, STEPS, mb, mn, mn / mb,
                   ["%.3g" % x for x in rates["base"]], ["%.3g" % x for x in rates["new"]]), flush=True)
