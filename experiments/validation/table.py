#!/usr/bin/env python3
"""Runs the engine's validation scenes through `spreadsense sim` and prints the README's
validation table (measured against the closed forms of shared/spec/physics.md).
Usage: python3 experiments/validation/table.py [path/to/spreadsense]"""
import json, math, os, subprocess, sys, tempfile

BIN = sys.argv[1] if len(sys.argv) > 1 else "build/spreadsense"
E, NU, RHO = 2e8, 0.3, 7900.0
ES = 1.0 / (2 * (1 - NU * NU) / E)


def preset(name):
    return json.loads(subprocess.check_output([BIN, "scene", "--preset", name]))


def sim(scene):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "scene.json")
        with open(path, "w") as f:
            json.dump(scene, f)
        subprocess.run([BIN, "sim", path, "--out", d, "--quiet"], check=False, stdout=subprocess.DEVNULL)
        with open(os.path.join(d, "result.json")) as f:
            return json.load(f)


def set_all(s, key, v):
    for t in ("po/po", "po/pl", "po/bl"):
        s["contact"][t][key] = v


def mass(r):
    return RHO * 4 / 3 * math.pi * r ** 3


rows = []
# Elastic head-on collisions against Hertz.
for target, radii in (("particle", [10, 10]), ("particle", [10, 30]), ("plate", [10]), ("plate", [30])):
    s = preset("collision")
    for k, v in (("restitution", 1.0), ("sliding_friction", 0.0), ("rolling_friction", 0.0), ("surface_energy", 0.0)):
        set_all(s, k, v)
    s["target"], s["radii_um"], s["normal_velocity_m_s"] = target, radii, 0.2
    r = sim(s)["metrics"]
    if len(radii) == 1:
        m, R = mass(radii[0] * 1e-6), radii[0] * 1e-6
    else:
        m0, m1 = mass(radii[0] * 1e-6), mass(radii[1] * 1e-6)
        m, R = m0 * m1 / (m0 + m1), radii[0] * radii[1] / (radii[0] + radii[1]) * 1e-6
    tc = 2.868 * (m * m / (R * ES * ES * 0.2)) ** 0.2
    dm = (15 * m * 0.04 / (16 * ES * math.sqrt(R))) ** 0.4
    label = f"{target} R={'/'.join(str(x) for x in radii)} um, v=0.2 m/s"
    rows.append((f"Hertz contact duration, {label}", tc, r["contact_duration_s"]))
    rows.append((f"Hertz max overlap, {label}", dm, r["max_overlap_m"]))
# Restitution.
for target in ("particle", "plate"):
    for e in (0.1, 0.3, 0.6, 0.9):
        s = preset("collision")
        set_all(s, "restitution", e)
        set_all(s, "surface_energy", 0.0)
        s["target"] = target
        s["radii_um"] = [10] if target == "plate" else [10, 10]
        s["normal_velocity_m_s"] = 0.2
        r = sim(s)["metrics"]
        rows.append((f"restitution e={e}, {target}", e, r["restitution_measured"]))
# JKR pull-off.
for gamma in (0.5e-3, 1e-3):
    s = preset("pull_off")
    s["contact"]["po/po"]["surface_energy"] = gamma
    r = sim(s)["metrics"]
    rows.append((f"JKR pull-off 3/2 pi gamma R*, gamma={gamma*1e3:g} mJ/m2, R=10/10 um", 1.5 * math.pi * gamma * 5e-6, r["pull_off_force_N"]))
# Slide to roll.
for mu in (0.3, 0.7):
    s = preset("rolling")
    set_all(s, "rolling_friction", 0.0)
    set_all(s, "sliding_friction", mu)
    s["max_time_s"], s["steps_after_stop"] = 0.003, 0
    r = sim(s)["metrics"]
    rows.append((f"slide-to-roll time 2v0/(7 mu g), mu={mu}, v0=0.01 m/s", 2 * 0.01 / (7 * mu * 9.81), r["roll_start_time_s"]))
    rows.append((f"slide-to-roll speed 5/7 v0, mu={mu}", 5 / 7 * 0.01, r["roll_start_velocity_m_s"]))
# Rolling deceleration.
for mu_ro in (0.05, 0.2):
    s = preset("rolling")
    set_all(s, "rolling_friction", mu_ro)
    s["velocity_m_s"], s["spin_rad_s"] = 0.005, 0.005 / 10e-6
    res = sim(s)["metrics"]
    rows.append((f"rolling deceleration 5/7 mu_ro g, mu_ro={mu_ro}", 5 / 7 * mu_ro * 9.81, res["rolling_deceleration_m_s2"]))
    rows.append((f"omega sign flips in 1e5 steps after stop, mu_ro={mu_ro}", 0, res["omega_sign_flips_after_stop"]))

print("| quantity | closed form | measured | deviation |")
print("| --- | --- | --- | --- |")
for name, ref, got in rows:
    dev = "exact" if ref == got else (f"{(got - ref) / ref * 100:+.2f} %" if ref else f"{got - ref:+g}")
    print(f"| {name} | {ref:.5g} | {got:.5g} | {dev} |")
