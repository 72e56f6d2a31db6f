#!/usr/bin/env python3
"""Side-by-side benchmark of spreadsense against LAMMPS and LIGGGHTS (issue 3).

Called by run.sh (full benchmark) and smoke.sh (tiny pipeline check). Every program is started
with an argument list (no shell); peer inputs get their values through `-var NAME VALUE`.

Steps: pour and settle a polydisperse base bed with the spreadsense packing scene (cached,
keyed by its settings), tile it periodically in x and y to the bed sizes, then from the same
data file run ours and each peer back to back, single thread, same material, time step, skin
and number of steps; repeat and take medians.
"""
import argparse
import datetime
import hashlib
import json
import math
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))

MATERIAL = {"E_Pa": 2e8, "nu": 0.3, "rho_kg_m3": 7900.0}
DT_S = 8e-9
SKIN_UM = 4.0          # 0.4 x mean radius (10 um): the engine's default, stated explicitly for all
# Gravity of the pour and of the timed runs. At 9.81 m/s^2 the contacts of this soft (2e8 Pa)
# powder overlap by ~1e-9..1e-11 m and the tiniest vibration opens them; at 200 m/s^2 the poured
# bed is loaded, static, and keeps its coordination through the runs. It does not change the
# work per contact.
GRAVITY = 200.0
MU_SL = 0.7
RESTITUTION = 0.6
GAMMA_POPO = 0.5e-3    # J/m^2, full model, particle-particle only
MU_RO = 0.05           # full model, every contact type
# Peer-only parameters of the full model (their formulations differ from ours, see README).
LAMMPS_KROLL = 10.0    # N/m, SDS rolling spring (order of the Mindlin k_t = 8 G* a of these contacts)
LAMMPS_GROLL = 0.0     # rolling dashpot off
LIGGGHTS_CED = 1.0e4   # J/m^3, SJKR cohesion energy density

# Base bed: poured once, then tiled in x and y. 2000 particles of uniform 10-30 um diameters
# in a 180 x 180 um periodic cell give a bed about 0.6 mm deep.
# The pour uses a raised gravity (the fall would take ~10 ms of simulated time at 9.81 m/s^2)
# and the engine's default skin; the relaxation then uses the benchmark's own settings.
BASE = {"particles": 2000, "box_um": [180.0, 180.0, 1300.0], "diameter_um": [10.0, 30.0],
        "pour_gravity_m_s2": GRAVITY, "pour_dt_fraction": 0.1, "pour_time_s": 0.006,
        "pour_ke_threshold_J": 2e-19, "pour_sliding_friction": MU_SL, "pour_skin_um": 0.0,
        "relax_steps": 20000}
# Tiles (nx, ny) of the base bed for each size.
TILES = {2000: (1, 1), 10000: (5, 1), 50000: (5, 5), 100000: (10, 5)}


def log(msg):
    print(msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- LAMMPS data files

def read_data(path):
    """Minimal reader for the engine's atom_style sphere data files."""
    with open(path) as f:
        lines = f.read().splitlines()
    d = {"box": [0.0] * 6, "atoms": [], "vel": {}}
    section = None
    for raw in lines[1:]:
        line = raw.split("#")[0].strip()
        if not line:
            continue
        w = line.split()
        if w[0] in ("Atoms", "Velocities"):
            section = w[0]
            continue
        if section is None:
            if len(w) == 4 and w[2] in ("xlo", "ylo", "zlo"):
                a = "xyz".index(w[2][0])
                d["box"][2 * a], d["box"][2 * a + 1] = float(w[0]), float(w[1])
            continue
        if section == "Atoms":
            d["atoms"].append([int(w[0]), int(w[1])] + [float(v) for v in w[2:7]])
        else:
            d["vel"][int(w[0])] = [float(v) for v in w[1:7]]
    return d


def write_data(path, d, title):
    with open(path, "w") as f:
        f.write(title + "\n\n%d atoms\n1 atom types\n\n" % len(d["atoms"]))
        b = d["box"]
        for a, n in enumerate("xyz"):
            f.write("%.17g %.17g %slo %shi\n" % (b[2 * a], b[2 * a + 1], n, n))
        f.write("\nAtoms # sphere\n\n")
        for at in d["atoms"]:
            f.write("%d %d %.17g %.17g %.17g %.17g %.17g 0 0 0\n" % tuple(at))
        f.write("\nVelocities\n\n")
        for at in d["atoms"]:
            v = d["vel"].get(at[0], [0.0] * 6)
            f.write("%d %.17g %.17g %.17g %.17g %.17g %.17g\n" % ((at[0],) + tuple(v)))


def tile_data(src, dst, nx, ny):
    """Periodic copies of a bed that is periodic in x and y: the same contacts, nx*ny times."""
    d = read_data(src)
    b = d["box"]
    lx, ly = b[1] - b[0], b[3] - b[2]
    out = {"box": [b[0], b[0] + nx * lx, b[2], b[2] + ny * ly, b[4], b[5]], "atoms": [], "vel": {}}
    nid = 0
    for iy in range(ny):
        for ix in range(nx):
            for at in d["atoms"]:
                nid += 1
                x = (at[4] - b[0]) % lx + b[0] + ix * lx
                y = (at[5] - b[2]) % ly + b[2] + iy * ly
                out["atoms"].append([nid, 1, at[2], at[3], x, y, at[6]])
                out["vel"][nid] = d["vel"].get(at[0], [0.0] * 6)
    write_data(dst, out, "spreadsense bench bed: %d x %d tiles of %s" % (nx, ny, os.path.basename(src)))
    return out


def sorted_copy(src, dst, cell):
    """Diagnostic only: the same bed with atoms ordered by spatial cell (as LAMMPS sorts its own)."""
    d = read_data(src)
    b = d["box"]
    key = lambda at: (int((at[6] - b[4]) / cell), int((at[5] - b[2]) / cell), int((at[4] - b[0]) / cell))
    d["atoms"].sort(key=key)
    renum = {}
    for k, at in enumerate(d["atoms"]):
        renum[at[0]] = k + 1
    d["vel"] = {renum[i]: v for i, v in d["vel"].items()}
    for at in d["atoms"]:
        at[0] = renum[at[0]]
    write_data(dst, d, "spreadsense bench bed, spatially sorted copy of %s" % os.path.basename(src))


# ---------------------------------------------------------------- running programs

def run_timed(argv, cwd, stdout_path, extra_env=None):
    """Runs argv (a list, no shell); returns (rc, wall seconds, child CPU seconds)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    # Ours sets its team size itself (--threads); this keeps the peers on one thread.
    env = dict(os.environ, OMP_NUM_THREADS="1", **(extra_env or {}))
    with open(stdout_path, "w") as out:
        rc = subprocess.call(argv, cwd=cwd, stdout=out, stderr=subprocess.STDOUT, env=env)
    wall = time.monotonic() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return rc, wall, cpu


def contact_params(full):
    one = lambda g: {"surface_energy": g, "sliding_friction": MU_SL,
                     "rolling_friction": MU_RO if full else 0.0, "restitution": RESTITUTION}
    return {"po/po": one(GAMMA_POPO if full else 0.0), "po/pl": one(0.0), "po/bl": one(0.0)}


class Bench:
    def __init__(self, args):
        self.args = args
        self.exe = os.path.abspath(args.spreadsense)
        self.work = os.path.abspath(args.work)
        os.makedirs(self.work, exist_ok=True)
        self.preset = json.loads(subprocess.check_output([self.exe, "scene", "--preset", "packing"]))
        self.lmp = shutil.which("lmp") if not args.no_peers else None
        self.lig = shutil.which("liggghts") if not args.no_peers else None
        self.counter = 0
        self.runs_dir = os.path.join(self.work, "runs", time.strftime("%Y%m%d-%H%M%S"))

    # ---- our engine
    def scene(self, **kw):
        s = json.loads(json.dumps(self.preset))
        s["material"] = dict(MATERIAL)
        s["surface_energy_reference_E_Pa"] = MATERIAL["E_Pa"]
        s["periodic"] = ["x", "y"]
        s["seed"] = 1
        s.update(kw)
        return s

    def run_ours(self, scene, threads, tag, prefix=(), extra_env=None):
        self.counter += 1
        d = os.path.join(self.runs_dir, "%03d_%s" % (self.counter, tag))
        os.makedirs(d, exist_ok=True)
        sp = os.path.join(d, "scene.json")
        with open(sp, "w") as f:
            json.dump(scene, f, indent=1)
        rc, wall, cpu = run_timed(list(prefix) + [self.exe, "sim", sp, "--out", d, "--threads", str(threads),
                                                  "--quiet"], d, os.path.join(d, "stdout.txt"), extra_env)
        res_path = os.path.join(d, "result.json")
        if rc != 0 or not os.path.exists(res_path):
            raise RuntimeError("spreadsense failed (rc %d), see %s" % (rc, d))
        with open(res_path) as f:
            res = json.load(f)
        if res["status"] != "ok":
            raise RuntimeError("spreadsense run %s: status %s: %s" % (d, res["status"], res["reason"]))
        t = res["timings"]
        return {"psps": t["particle_steps_per_s"], "loop_s": t["wall_time_s"], "steps": t["steps"],
                "particles": t["particles"], "kernel": t["kernel"], "threads": t["threads"],
                "process_wall_s": wall, "process_cpu_s": cpu,
                "mean_coordination": res["metrics"].get("mean_coordination"),
                "neighbour_rebuilds": res["metrics"].get("neighbour_rebuilds"),
                "memory_bytes_per_particle": res["metrics"].get("memory_bytes_per_particle"),
                "max_overlap_ratio": res["metrics"].get("max_overlap_ratio"), "dir": d}

    def bed_scene(self, data, steps, full, kernel="auto"):
        b = read_data(data)["box"]
        box_um = [(b[1] - b[0]) * 1e6, (b[3] - b[2]) * 1e6, max(10.0, b[5] * 1e6 * 1.5)]
        s = self.scene(contact=contact_params(full), dt_s=DT_S, gravity_m_s2=GRAVITY, kernel=kernel,
                       initial_state={"lammps_data": os.path.abspath(data)}, box_um=box_um,
                       steps=steps, skin_um=SKIN_UM, ke_threshold_J=0.0)
        for k in ("particles", "diameter_um", "settle_time_s", "dt_fraction"):
            s.pop(k, None)
        return s

    # ---- peers
    def run_peer(self, peer, model, data, steps, prefix=()):
        exe = self.lmp if peer == "lammps" else self.lig
        incdir = os.path.join(HERE, peer)
        self.counter += 1
        d = os.path.join(self.runs_dir, "%03d_%s_%s" % (self.counter, peer, model))
        os.makedirs(d, exist_ok=True)
        var = {"incdir": incdir, "data": os.path.abspath(data), "skin": "%.9g" % (SKIN_UM * 1e-6),
               "dt": "%.9g" % DT_S, "steps": str(steps), "g": "%.9g" % GRAVITY,
               "E": "%.9g" % MATERIAL["E_Pa"], "nu": "%.9g" % MATERIAL["nu"], "e": "%.9g" % RESTITUTION,
               "mu": "%.9g" % MU_SL}
        if model == "full":
            var.update({"gamma": "%.9g" % GAMMA_POPO, "muro": "%.9g" % MU_RO})
            if peer == "lammps":
                var.update({"kroll": "%.9g" % LAMMPS_KROLL, "groll": "%.9g" % LAMMPS_GROLL})
            else:
                var.update({"ced": "%.9g" % LIGGGHTS_CED})
        argv = list(prefix) + [exe, "-log", "none", "-in", os.path.join(incdir, model + ".in")]
        for k, v in var.items():
            argv += ["-var", k, v]
        out = os.path.join(d, "screen.txt")
        rc, wall, cpu = run_timed(argv, d, out)
        with open(out) as f:
            text = f.read()
        if steps == 0:
            return {"process_cpu_s": cpu, "process_wall_s": wall, "dir": d}
        m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
        if rc != 0 or not m:
            raise RuntimeError("%s failed (rc %d), see %s" % (peer, rc, out))
        loop, procs, nsteps, natoms = float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))
        r = {"psps": natoms * nsteps / loop, "loop_s": loop, "steps": nsteps, "particles": natoms,
             "procs": procs, "process_wall_s": wall, "process_cpu_s": cpu, "dir": d,
             "unoptimized_model_warning": "not located in any whitelist" in text}
        nb = re.search(r"Neighbor list builds = (\d+)", text)
        if nb:
            r["neighbour_rebuilds"] = int(nb.group(1))
        # thermo: "step atoms coordination" at the first and the last step
        rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s*$", text, re.M)
        if rows:
            r["mean_coordination_start"] = float(rows[0][2])
            r["mean_coordination"] = float(rows[-1][2])
        return r

    def peers(self):
        return [p for p, exe in (("lammps", self.lmp), ("liggghts", self.lig)) if exe]

    def versions(self):
        v = {}
        try:
            v["spreadsense"] = subprocess.check_output(["git", "-C", REPO, "describe", "--always", "--dirty"],
                                                       text=True).strip()
        except (OSError, subprocess.CalledProcessError):
            v["spreadsense"] = "unknown"
        with open(self.exe, "rb") as f:
            v["spreadsense_binary_sha256"] = hashlib.sha256(f.read()).hexdigest()
        for name, exe in (("lammps", self.lmp), ("liggghts", self.lig)):
            if not exe:
                continue
            # Both print their banner, e.g. "LAMMPS (29 Sep 2021 - Update 2)", on start-up.
            # LIGGGHTS writes log.liggghts even with -log none: run it inside the work folder.
            txt = subprocess.run([exe, "-log", "none"], input="", capture_output=True, text=True,
                                 cwd=self.work).stdout
            m = re.search(r"^(LAMMPS|LIGGGHTS) \(([^)]*)\)", txt, re.M)
            pkg = subprocess.run(["dpkg-query", "-W", "-f=${Version}", name], capture_output=True, text=True)
            v[name] = {"banner": m.group(0) if m else "unknown",
                       "debian_package": pkg.stdout.strip() if pkg.returncode == 0 else None,
                       "binary": exe}
        return v

    # ---- bed preparation
    def base_bed(self, base):
        key = hashlib.sha256(json.dumps([base, MATERIAL, MU_SL, RESTITUTION, SKIN_UM, DT_S],
                                        sort_keys=True).encode()).hexdigest()[:12]
        d = os.path.join(self.work, "bed_" + key)
        data = os.path.join(d, "relaxed", "final_state.data")
        info_path = os.path.join(d, "bed.json")
        os.makedirs(d, exist_ok=True)
        n, box = base["particles"], base["box_um"]
        lo, hi = base["diameter_um"]
        pour_contact = contact_params(False)
        for c in pour_contact.values():
            c["sliding_friction"] = base["pour_sliding_friction"]
        s = self.scene(particles=n, diameter_um={"min": lo, "max": hi}, box_um=list(box),
                       contact=pour_contact, gravity_m_s2=base["pour_gravity_m_s2"],
                       dt_fraction=base["pour_dt_fraction"], settle_time_s=base["pour_time_s"],
                       ke_threshold_J=base["pour_ke_threshold_J"], skin_um=base["pour_skin_um"])
        log("base bed: pouring %d particles into %.0f x %.0f x %.0f um (g = %g m/s^2) ..."
            % (n, box[0], box[1], box[2], base["pour_gravity_m_s2"]))
        pour = self.run_settle(s, os.path.join(d, "pour"))
        # Relax with the benchmark's own time step and skin, so the runs start from (near)
        # static equilibrium of the very model (a) they time.
        log("base bed: relaxing %d steps at g = %g m/s^2 ..." % (base["relax_steps"], GRAVITY))
        rs = self.bed_scene(os.path.join(d, "pour", "final_state.data"), base["relax_steps"], False)
        relax = self.run_settle(rs, os.path.join(d, "relaxed"))
        info = {"base": base, "pour": pour, "relax": relax, "dir": d}
        with open(info_path, "w") as f:
            json.dump(info, f, indent=1)
        return data, info

    def run_settle(self, scene, d):
        """Runs one preparation phase, or reuses its output when the same scene already ran."""
        os.makedirs(d, exist_ok=True)
        sp, rp = os.path.join(d, "scene.json"), os.path.join(d, "result.json")
        reuse = False
        if not self.args.fresh and all(os.path.exists(x) for x in (sp, rp, os.path.join(d, "final_state.data"))):
            with open(sp) as f:
                reuse = json.load(f) == scene
        rc, wall = 0, None
        if not reuse:
            with open(sp, "w") as f:
                json.dump(scene, f, indent=1)
            threads = str(self.args.prep_threads)
            rc, wall, cpu = run_timed([self.exe, "sim", sp, "--out", d, "--threads", threads, "--quiet"], d,
                                      os.path.join(d, "stdout.txt"))
        with open(rp) as f:
            res = json.load(f)
        if wall is None:
            wall = res["timings"]["wall_time_s"]
        if rc != 0 or res["status"] != "ok":
            raise RuntimeError("bed preparation failed in %s: %s" % (d, res.get("reason")))
        m, t = res["metrics"], res["timings"]
        log("  %s: %d steps in %.0f s, coordination %.2f, packing fraction %.3f, max overlap %.4f"
            % (os.path.basename(d), t["steps"], wall, m["mean_coordination"], m["packing_fraction"],
               m["max_overlap_ratio"]))
        return {"steps": t["steps"], "dt_s": t["dt_s"], "wall_s": wall,
                "mean_coordination": m["mean_coordination"], "packing_fraction": m["packing_fraction"],
                "bed_height_um": m["bed_height_um"], "max_overlap_ratio": m["max_overlap_ratio"],
                "kinetic_energy_J": m["kinetic_energy_J"], "wall_contacts": m["wall_contacts"]}

    def sized_bed(self, base_data, n):
        nx, ny = TILES[n]
        path = os.path.join(os.path.dirname(os.path.dirname(base_data)), "bed_%d.data" % n)
        if not os.path.exists(path) or self.args.fresh:
            tile_data(base_data, path, nx, ny)
        return path


def med(runs, key="psps"):
    return statistics.median(r[key] for r in runs)


def med_opt(runs, key):
    vals = [r[key] for r in runs if r.get(key)]
    return statistics.median(vals) if vals else None


def fmt(x):
    return "%.3g" % x if x is not None else "-"


def benchmark(args):
    b = Bench(args)
    t_start = time.time()
    load0 = os.getloadavg()
    base = dict(BASE)
    if args.smoke:
        base.update({"particles": 500, "box_um": [110.0, 110.0, 250.0], "pour_time_s": 0.0005,
                     "relax_steps": 200, "pour_ke_threshold_J": 0.0})
    base_data, bed_info = b.base_bed(base)
    n_main = args.particles
    if args.smoke:
        main_data = base_data
        sizes = []
    else:
        main_data = b.sized_bed(base_data, n_main)
        sizes = [n for n in args.sizes]
    steps, reps = args.steps, args.repeats
    peers = b.peers()
    out = {"generated_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "command": " ".join(["experiments/bench/run.sh"] + sys.argv[2:]) if not args.smoke else "smoke",
           "machine": {"cpus": os.cpu_count(), "loadavg_start": load0},
           "versions": b.versions(),
           "settings": {"material": MATERIAL, "dt_s": DT_S, "skin_um": SKIN_UM, "gravity_m_s2": GRAVITY,
                        "steps": steps, "repeats": reps, "sliding_friction": MU_SL, "restitution": RESTITUTION,
                        "full_model": {"gamma_popo_J_m2": GAMMA_POPO, "mu_ro": MU_RO,
                                       "lammps_rolling_sds": {"k_roll_N_m": LAMMPS_KROLL,
                                                              "gamma_roll": LAMMPS_GROLL},
                                       "liggghts_sjkr_cohesion_energy_density_J_m3": LIGGGHTS_CED},
                        "threads_per_run": 1, "nice": os.nice(0)},
           "bed": {"file": os.path.relpath(main_data, REPO) if main_data.startswith(REPO) else main_data,
                   "base": bed_info},
           "targets": {"vs_faster_peer": 2.0, "threads_2_vs_1": 1.7, "specialised_vs_general": 1.3,
                       "size_spread_max": 1.3, "bytes_per_particle_max": 1024}}
    log("bed for the comparisons: %s" % main_data)

    # (a) and (b): ours and each peer back to back, repeated. Besides each code's own loop
    # timer (wall clock), a CPU-time rate: process CPU time less that of a 0-step run of the
    # same input (set-up, reading the bed), which a loaded machine inflates far less.
    comp = {}
    for model, full in (("hertz_mindlin", False), ("full", True)):
        peer_model = "full" if full else "hm"
        # "spreadsense_baseline": our kernel held to the baseline x86-64 instruction set
        # (SSE2), as the peers' Debian builds are, instead of the AVX2/AVX-512 version the CPU
        # allows (same results, bit for bit).
        codes = ["spreadsense", "spreadsense_baseline"] + peers

        def run_one(code, n):
            if code == "spreadsense":
                return b.run_ours(b.bed_scene(main_data, n, full), 1, model)
            if code == "spreadsense_baseline":
                return b.run_ours(b.bed_scene(main_data, n, full), 1, model + "_baseline",
                                  extra_env={"SPREADSENSE_SIMD": "baseline"})
            return b.run_peer(code, peer_model, main_data, n)
        setup_cpu = {code: run_one(code, 0)["process_cpu_s"] for code in codes}
        runs = {code: [] for code in codes}
        for rep in range(reps):
            log("%s: repeat %d/%d" % (model, rep + 1, reps))
            for code in codes:
                r = run_one(code, steps)
                loop_cpu = r["process_cpu_s"] - setup_cpu[code]
                r["setup_cpu_s"] = setup_cpu[code]
                r["psps_cpu"] = r["particles"] * r["steps"] / loop_cpu if loop_cpu > 0 else None
                runs[code].append(r)
        c = {k: {"median_particle_steps_per_s": med(v), "median_particle_steps_per_cpu_s": med_opt(v, "psps_cpu"),
                 "runs": v} for k, v in runs.items()}
        ours, ours_cpu = c["spreadsense"]["median_particle_steps_per_s"], c["spreadsense"]["median_particle_steps_per_cpu_s"]
        if peers:
            fastest = max(peers, key=lambda p: c[p]["median_particle_steps_per_s"])
            c["faster_peer"] = fastest
            c["ratio_vs_faster_peer"] = ours / c[fastest]["median_particle_steps_per_s"]
            for p in peers:
                c["ratio_vs_" + p] = ours / c[p]["median_particle_steps_per_s"]
                pc = c[p]["median_particle_steps_per_cpu_s"]
                c["cpu_ratio_vs_" + p] = ours_cpu / pc if ours_cpu and pc else None
            cpu_ratios = [c["cpu_ratio_vs_" + p] for p in peers if c["cpu_ratio_vs_" + p]]
            c["cpu_ratio_vs_faster_peer"] = min(cpu_ratios) if cpu_ratios else None
            c["baseline_simd_ratio_vs_faster_peer"] = (c["spreadsense_baseline"]["median_particle_steps_per_s"] /
                                                       c[fastest]["median_particle_steps_per_s"])
        comp[model] = c
    out["comparisons"] = comp

    if not args.smoke:
        # Thread scaling (full model, the spreading scenes' configuration): as a user runs it
        # (libgomp's default wait policy: threads spin at barriers), and with
        # OMP_WAIT_POLICY=passive (threads sleep at once), which matters on a loaded machine.
        t1, t2, t2p = [], [], []
        for rep in range(reps):
            log("threads: repeat %d/%d" % (rep + 1, reps))
            t1.append(b.run_ours(b.bed_scene(main_data, steps, True), 1, "full_t1"))
            t2.append(b.run_ours(b.bed_scene(main_data, steps, True), 2, "full_t2"))
            t2p.append(b.run_ours(b.bed_scene(main_data, steps, True), 2, "full_t2_passive",
                                  extra_env={"OMP_WAIT_POLICY": "passive"}))
        out["threads"] = {"model": "full", "t1": {"median_particle_steps_per_s": med(t1), "runs": t1},
                          "t2": {"median_particle_steps_per_s": med(t2), "runs": t2},
                          "t2_passive_wait": {"median_particle_steps_per_s": med(t2p), "runs": t2p},
                          "speedup_2_vs_1": med(t2) / med(t1),
                          "speedup_2_vs_1_passive_wait": med(t2p) / med(t1)}
        # Specialised kernel against the general one, adhesion and rolling off.
        ka, kg = [], []
        for rep in range(reps):
            log("kernel: repeat %d/%d" % (rep + 1, reps))
            ka.append(b.run_ours(b.bed_scene(main_data, steps, False, "auto"), 1, "kernel_auto"))
            kg.append(b.run_ours(b.bed_scene(main_data, steps, False, "general"), 1, "kernel_general"))
        out["kernel"] = {"model": "hertz_mindlin", "specialised": {"median_particle_steps_per_s": med(ka), "runs": ka},
                         "general": {"median_particle_steps_per_s": med(kg), "runs": kg},
                         "ratio_specialised_vs_general": med(ka) / med(kg)}
        # Size scaling (Hertz-Mindlin, 1 thread); fewer steps for the big beds. The spatially
        # sorted copy is a diagnostic of memory locality, not part of the target.
        sz = []
        for n in sizes:
            data = b.sized_bed(base_data, n)
            nsteps = max(200, int(steps * min(1.0, n_main / n)))
            rs, rsort = [], []
            sdata = None
            if n in args.sorted_diag:
                sdata = data.replace(".data", "_sorted.data")
                if not os.path.exists(sdata) or args.fresh:
                    sorted_copy(data, sdata, 30e-6)
            for rep in range(reps):
                log("size %d: repeat %d/%d (%d steps)" % (n, rep + 1, reps, nsteps))
                rs.append(b.run_ours(b.bed_scene(data, nsteps, False), 1, "size_%d" % n))
                if sdata:
                    rsort.append(b.run_ours(b.bed_scene(sdata, nsteps, False), 1, "size_%d_sorted" % n))
            e = {"particles": n, "steps": nsteps, "median_particle_steps_per_s": med(rs),
                 "ns_per_particle_step": 1e9 / med(rs),
                 "bytes_per_particle": rs[0]["memory_bytes_per_particle"],
                 "mean_coordination": rs[0]["mean_coordination"], "runs": rs}
            if rsort:
                e["sorted_input_median_particle_steps_per_s"] = med(rsort)
                e["sorted_runs"] = rsort
            sz.append(e)
        if sz:
            ns = [e["ns_per_particle_step"] for e in sz]
            out["sizes"] = {"model": "hertz_mindlin", "beds": sz, "spread_max_over_min": max(ns) / min(ns)}
    if args.instructions and not args.smoke:
        out["instructions"] = instruction_counts(b, main_data, peers, args.instr_steps)
    if args.smoke:
        smoke_checks(b, out, base_data, peers)
    main_ours = comp["hertz_mindlin"]["spreadsense"]["runs"][0]
    out["memory_bytes_per_particle"] = {
        "hertz_mindlin_1_thread": main_ours["memory_bytes_per_particle"],
        "full_1_thread": comp["full"]["spreadsense"]["runs"][0]["memory_bytes_per_particle"]}
    if "threads" in out:
        out["memory_bytes_per_particle"]["full_2_threads"] = out["threads"]["t2"]["runs"][0]["memory_bytes_per_particle"]
    out["machine"]["loadavg_end"] = os.getloadavg()
    out["elapsed_s"] = time.time() - t_start
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    print_table(out, peers)
    return out


def instruction_counts(b, data, peers, steps):
    """Instructions per particle-step of the stepping loop only, from callgrind: repeatable
    whatever else the machine runs (but blind to cache misses and instruction latency)."""
    vg = shutil.which("valgrind")
    if not vg:
        log("valgrind not found: no instruction counts")
        return None
    res = {"steps": steps, "tool": "valgrind --tool=callgrind, collection toggled on the run loop"}
    for model, full in (("hertz_mindlin", False), ("full", True)):
        res[model] = {}
        for code in ["spreadsense"] + peers:
            log("instructions: %s %s (%d steps under callgrind)" % (model, code, steps))
            cg = os.path.join(b.runs_dir, "callgrind_%s_%s.out" % (model, code))
            fn = "ss::System::run*" if code == "spreadsense" else "LAMMPS_NS::Verlet::run*"
            prefix = [vg, "--tool=callgrind", "--toggle-collect=" + fn, "--callgrind-out-file=" + cg]
            if code == "spreadsense":
                r = b.run_ours(b.bed_scene(data, steps, full), 1, "callgrind_" + model, prefix)
            else:
                r = b.run_peer(code, "full" if full else "hm", data, steps, prefix)
            total = None
            with open(cg) as f:
                for line in f:
                    if line.startswith(("totals:", "summary:")):
                        total = int(line.split()[1])
            if not total:
                raise RuntimeError("no instruction total in " + cg)
            res[model][code] = {"instructions": total, "per_particle_step": total / (r["particles"] * r["steps"]),
                                "callgrind_file": cg}
        ours = res[model]["spreadsense"]["per_particle_step"]
        for p in peers:
            res[model]["ratio_vs_" + p] = res[model][p]["per_particle_step"] / ours
    return res


def smoke_checks(b, out, base_data, peers):
    """The pipeline's outputs make sense (no timing claims)."""
    for model, c in out["comparisons"].items():
        for name in ["spreadsense"] + peers:
            for r in c[name]["runs"]:
                if not (r["psps"] > 0 and math.isfinite(r["psps"])):
                    raise RuntimeError("%s %s: particle-steps/s %r" % (model, name, r["psps"]))
                if not r.get("mean_coordination"):
                    raise RuntimeError("%s %s: no contacts in the bed (coordination %r)"
                                       % (model, name, r.get("mean_coordination")))
                if r["particles"] != out["bed"]["base"]["base"]["particles"]:
                    raise RuntimeError("%s %s: %d particles" % (model, name, r["particles"]))
    tiled = os.path.join(b.work, "tiled_2x1.data")
    tile_data(base_data, tiled, 2, 1)
    r = b.run_ours(b.bed_scene(tiled, 20, False), 1, "tiled")
    n = out["bed"]["base"]["base"]["particles"]
    if r["particles"] != 2 * n:
        raise RuntimeError("tiled bed has %d particles, expected %d" % (r["particles"], 2 * n))
    log("smoke checks passed")


def print_table(o, peers):
    p = lambda s="": print(s)
    v = o["versions"]
    p("spreadsense benchmark (%s), %d steps, dt %g s, skin %g um, %d repeat(s), medians, 1 thread unless stated"
      % (v.get("spreadsense"), o["settings"]["steps"], o["settings"]["dt_s"], o["settings"]["skin_um"],
         o["settings"]["repeats"]))
    for name in peers:
        p("  %s: %s (Debian %s)" % (name, v[name]["banner"], v[name]["debian_package"]))
    base = o["bed"]["base"]
    rel = base["relax"]
    p("  bed: %s; base bed %d particles, coordination %.2f, packing fraction %.3f after relaxing"
      % (o["bed"]["file"], base["base"]["particles"], rel["mean_coordination"], rel["packing_fraction"]))
    p("  load average at start %.1f, at end %.1f (shared machine)" % (o["machine"]["loadavg_start"][0],
                                                                    o["machine"]["loadavg_end"][0]))
    p()
    hdr = "%-16s %14s" % ("model", "ours [p-st/s]")
    for name in peers:
        hdr += " %14s %8s" % (name + " [p-st/s]", "ratio")
    hdr += " %10s %s" % ("vs faster", "(target 2)")
    p("wall clock (each code's own loop timer):")
    p(hdr)
    for model, c in o["comparisons"].items():
        line = "%-16s %14s" % (model, fmt(c["spreadsense"]["median_particle_steps_per_s"]))
        for name in peers:
            line += " %14s %8s" % (fmt(c[name]["median_particle_steps_per_s"]), fmt(c["ratio_vs_" + name]))
        if peers:
            line += " %10s" % fmt(c["ratio_vs_faster_peer"])
        p(line)
    if peers:
        p("ours held to the baseline instruction set (SPREADSENSE_SIMD=baseline, SSE2 like the peers' builds):")
        for model, c in o["comparisons"].items():
            if "spreadsense_baseline" in c:
                p("%-16s %14s %8s vs faster peer" % (model, fmt(c["spreadsense_baseline"]["median_particle_steps_per_s"]),
                                                     fmt(c.get("baseline_simd_ratio_vs_faster_peer"))))
    p("CPU time (process CPU less a 0-step run's; less sensitive to other load):")
    for model, c in o["comparisons"].items():
        line = "%-16s %14s" % (model, fmt(c["spreadsense"]["median_particle_steps_per_cpu_s"]))
        for name in peers:
            line += " %14s %8s" % (fmt(c[name]["median_particle_steps_per_cpu_s"]), fmt(c.get("cpu_ratio_vs_" + name)))
        if peers:
            line += " %10s" % fmt(c.get("cpu_ratio_vs_faster_peer"))
        p(line)
    ins = o.get("instructions")
    if ins:
        p("instructions per particle-step (callgrind, %d steps; ratio = peer / ours):" % ins["steps"])
        for model in ("hertz_mindlin", "full"):
            line = "%-16s %14.0f" % (model, ins[model]["spreadsense"]["per_particle_step"])
            for name in peers:
                line += " %14.0f %8s" % (ins[model][name]["per_particle_step"], fmt(ins[model]["ratio_vs_" + name]))
            p(line)
    p()
    p("%-16s %14s %14s" % ("coordination", "ours", "  ".join(peers)))
    for model, c in o["comparisons"].items():
        vals = ["%.2f" % c[k]["runs"][0]["mean_coordination"] if c[k]["runs"][0].get("mean_coordination") is not None
                else "-" for k in ["spreadsense"] + peers]
        p("%-16s %14s %14s" % (model + " (end)", vals[0], "  ".join(vals[1:])))
    if "threads" in o:
        t = o["threads"]
        p()
        p("threads (full model): 1 thread %s, 2 threads %s p-st/s, speed-up %.2f (target 1.7)"
          % (fmt(t["t1"]["median_particle_steps_per_s"]), fmt(t["t2"]["median_particle_steps_per_s"]),
             t["speedup_2_vs_1"]))
        p("  with OMP_WAIT_POLICY=passive: 2 threads %s p-st/s, speed-up %.2f"
          % (fmt(t["t2_passive_wait"]["median_particle_steps_per_s"]), t["speedup_2_vs_1_passive_wait"]))
    if "kernel" in o:
        k = o["kernel"]
        p("kernel (Hertz-Mindlin): specialised %s, general %s p-st/s, ratio %.2f (target 1.3)"
          % (fmt(k["specialised"]["median_particle_steps_per_s"]), fmt(k["general"]["median_particle_steps_per_s"]),
             k["ratio_specialised_vs_general"]))
    if "sizes" in o:
        p()
        p("%10s %7s %14s %14s %12s %18s" % ("particles", "steps", "p-st/s", "ns/p-step", "bytes/part.",
                                            "sorted input p-st/s"))
        for e in o["sizes"]["beds"]:
            p("%10d %7d %14s %14.1f %12.0f %18s" % (e["particles"], e["steps"], fmt(e["median_particle_steps_per_s"]),
                                                  e["ns_per_particle_step"], e["bytes_per_particle"],
                                                  fmt(e.get("sorted_input_median_particle_steps_per_s"))))
        p("time per particle-step, max/min over sizes: %.2f (target <= 1.3)" % o["sizes"]["spread_max_over_min"])
    m = o["memory_bytes_per_particle"]
    p("memory: %s bytes/particle (target <= 1024, incl. contact history)"
      % ", ".join("%s %.0f" % (k, val) for k, val in m.items()))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spreadsense", default=os.path.join(REPO, "build", "spreadsense"))
    ap.add_argument("--work", default=os.path.join(REPO, "build", "bench"))
    ap.add_argument("--json", default=os.path.join(HERE, "results", "latest.json"))
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--particles", type=int, default=10000, choices=sorted(TILES))
    ap.add_argument("--sizes", type=int, nargs="*", default=sorted(TILES), choices=sorted(TILES))
    ap.add_argument("--sorted-diag", type=int, nargs="*", default=[10000, 100000])
    ap.add_argument("--prep-threads", type=int, default=2)
    ap.add_argument("--fresh", action="store_true", help="pour the base bed again")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--no-instructions", dest="instructions", action="store_false",
                    help="skip the callgrind instruction counts")
    ap.add_argument("--instr-steps", type=int, default=200)
    ap.add_argument("--smoke", action="store_true", help="tiny pipeline check: 500 particles, no timing claims")
    args = ap.parse_args()
    if args.smoke:
        args.steps, args.repeats = min(args.steps, 200), 1
    try:
        benchmark(args)
    except RuntimeError as e:
        log("benchmark failed: %s" % e)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
