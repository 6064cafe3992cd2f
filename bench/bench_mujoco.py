#!/usr/bin/env python3
"""AGRO's simulator beside MuJoCo simulating the same robot in flight.

An MJCF is built from robot.yaml: a free base (mass and inertia about its CoM), four wheel
modules fixed to it at the freefall steering (alpha = 45 deg), each carrying a rotor on a
hinge along its axle with the spin inertia, driven by a motor actuator (the reaction acts
on the module, so on the base). No contacts. Both engines start from the same attitude at
rest, get the same constant wheel torques for 0.5 s at 1 kHz with RK4, and the script
prints both step rates (best of 3, measured in this run) and the attitude difference
between them at 0.5 s (aim: under 0.01 deg), plus the wheel speed difference.

MuJoCo is a benchmark-only dependency (bench/requirements.txt): when it is missing the
script installs that pin into the running interpreter's environment first.

    eval "$(./agro env)" && . install/local_setup.bash
    python bench/bench_mujoco.py [--torques 0.5 -0.3 0.4 -0.2]
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import subprocess
import sys
import time
from typing import Optional, Sequence

import numpy as np

from agro_common.robot_model import RobotParams
from agro_bringup.param_files import robot_params
from agro_common.rotations import quat_multiply
from agro_sim.dynamics import MODE_TORQUE
from agro_sim.scenarios import get_scenario
from agro_sim.simulation import Simulation

HERE = os.path.dirname(os.path.abspath(__file__))
DURATION_S = 0.5
DT_S = 0.001


def import_mujoco():
    """mujoco, installed from bench/requirements.txt on first use."""
    try:
        import mujoco
    except ImportError:
        print('installing the benchmark-only dependency (bench/requirements.txt) ...',
              flush=True)
        subprocess.run([sys.executable, '-m', 'pip', 'install', '-q', '-r',
                        os.path.join(HERE, 'requirements.txt')], check=True)
        import mujoco
    return mujoco


def mjcf(robot: RobotParams, steering_rad: Sequence[float]) -> str:
    """Return the robot as MJCF: base, four modules at the given steering, four rotors."""
    tiny = 1e-7
    jb = robot.base_inertia_kg_m2
    a2, b2 = robot.wheelbase_m / 2, robot.track_m / 2
    corners = [(a2, -b2), (a2, b2), (-a2, b2), (-a2, -b2)]   # FR, FL, RL, RR
    side = [-1.0, 1.0, 1.0, -1.0]
    parts = []
    for i, ((x, y), d) in enumerate(zip(corners, steering_rad)):
        n = (-math.sin(d), math.cos(d), 0.0)
        c = side[i] * robot.steering_offset_m
        wx, wy = x + c * n[0], y + c * n[1]
        # module frame: rotated by delta about z, so its local y is the axle
        q = (math.cos(d / 2), 0.0, 0.0, math.sin(d / 2))
        jd, js = robot.wheel_diametral_inertia_kg_m2, robot.wheel_spin_inertia_kg_m2
        parts.append(f"""
      <body name="module{i}" pos="{wx!r} {wy!r} 0" quat="{q[0]!r} {q[1]!r} {q[2]!r} {q[3]!r}">
        <inertial pos="0 0 0" mass="{robot.wheel_module_mass_kg - tiny!r}"
                  diaginertia="{jd - js / 2!r} {tiny!r} {jd - js / 2!r}"/>
        <body name="rotor{i}">
          <joint name="wheel{i}" type="hinge" axis="0 1 0" damping="0" armature="0"/>
          <inertial pos="0 0 0" mass="{tiny!r}" diaginertia="{js / 2!r} {js!r} {js / 2!r}"/>
        </body>
      </body>""")
    motors = ''.join(f'\n    <motor joint="wheel{i}" gear="1"/>' for i in range(4))
    return f"""<mujoco model="agro">
  <option timestep="{DT_S!r}" integrator="RK4" gravity="0 0 -9.80665">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="base" pos="0 0 10">
      <freejoint/>
      <inertial pos="0 0 0" mass="{robot.base_mass_kg!r}"
                diaginertia="{jb[0]!r} {jb[1]!r} {jb[2]!r}"/>{''.join(parts)}
    </body>
  </worldbody>
  <actuator>{motors}
  </actuator>
</mujoco>"""


def angle_deg(qa_xyzw: np.ndarray, qb_xyzw: np.ndarray) -> float:
    """Angle of the rotation between two orientations [deg]."""
    conj = np.concatenate([-qb_xyzw[:3], qb_xyzw[3:]])
    d = quat_multiply(qa_xyzw, conj)
    return math.degrees(2.0 * math.atan2(np.linalg.norm(d[:3]), abs(d[3])))


def main(argv: Optional[Sequence[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--torques', type=float, nargs=4, default=[0.5, -0.3, 0.4, -0.2],
                    metavar='NM', help='constant wheel torques FR FL RL RR [N m]')
    args = ap.parse_args(argv)
    mujoco = import_mujoco()
    robot = robot_params()
    tau = np.array(args.torques)
    steps = int(round(DURATION_S / DT_S))
    sc = dataclasses.replace(get_scenario('drop'), hold_time_s=0.0, height_m=50.0)

    # --- ours
    def ours() -> Simulation:
        sim = Simulation(robot, [sc])
        sim.set_wheel_command(MODE_TORQUE, tau[None])
        sim.set_steering_command(np.array(sc.steering_rad)[None])
        return sim

    ours().step(2)                                   # load the kernel
    best_ours = math.inf
    for _ in range(3):
        sim = ours()
        t0 = time.perf_counter()
        sim.step(steps)
        best_ours = min(best_ours, time.perf_counter() - t0)
    q_ours = sim.state.q[0]
    ws_ours = sim.kin.wheel_speed[0]

    # --- MuJoCo
    model = mujoco.MjModel.from_xml_string(mjcf(robot, sc.steering_rad))
    q0 = sim.scenarios[0]
    start = Simulation(robot, [sc])
    qs = start.state.q[0]                            # [x, y, z, w]

    def theirs():
        data = mujoco.MjData(model)
        data.qpos[3:7] = [qs[3], qs[0], qs[1], qs[2]]  # MuJoCo quaternions are [w, x, y, z]
        data.ctrl[:] = tau
        mujoco.mj_forward(model, data)
        return data

    best_mj = math.inf
    for _ in range(3):
        data = theirs()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=steps)     # the loop in C, as fair as it gets
        best_mj = min(best_mj, time.perf_counter() - t0)
    w, x, y, z = data.qpos[3:7]
    q_mj = np.array([x, y, z, w])
    # wheel speed relative to its module: the hinge velocities
    ws_mj = np.array(data.qvel[6:10])
    diff = angle_deg(q_ours, q_mj)
    turned = angle_deg(q_ours, qs)
    del q0

    rate_ours, rate_mj = steps / best_ours, steps / best_mj
    load = os.getloadavg()[0]
    print(f'AGRO flight, {DURATION_S} s at {1 / DT_S:.0f} Hz RK4, '
          f'wheel torques {tau.tolist()} N m, '
          f'steering alpha = 45 deg; {os.cpu_count()} CPUs, load average {load:.1f}')
    print(f'  agro_sim kernel : {rate_ours:12,.0f} steps/s (one Simulation.step({steps}) call)')
    print(f'  MuJoCo {mujoco.__version__:<8} : {rate_mj:12,.0f} steps/s '
          f'(one mj_step(nstep={steps}) '
          f'call)')
    print(f'  ratio agro/MuJoCo: {rate_ours / rate_mj:.2f}x (aim >= 1)')
    ok = 'meets' if diff < 0.01 else 'MISSES'
    print(f'  attitude difference at {DURATION_S} s: {diff:.2e} deg (the base turned '
          f'{turned:.2f} deg; aim < 0.01 deg: {ok})')
    print(f'  wheel speed difference: {np.max(np.abs(ws_ours - ws_mj)):.2e} rad/s '
          f'(speeds {np.round(ws_ours, 2).tolist()} rad/s)')


if __name__ == '__main__':
    from results import run_recorded
    sys.exit(run_recorded('bench_mujoco', main))
