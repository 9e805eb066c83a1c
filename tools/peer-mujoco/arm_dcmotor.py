"""Time a peer: MuJoCo's dcmotor actuator (inductance, LuGre friction) on a two-link arm like
host-sim's, stepped as host-sim steps its plant (RK4, 4 substeps per 50 us control tick).

    python3 -m venv /tmp/mj && /tmp/mj/bin/pip install mujoco==4.0.1
    /tmp/mj/bin/python tools/peer-mujoco/arm_dcmotor.py

The arm: two 1 m links in a vertical plane (host-sim's paper arm has a1 = a2 = 1 m), SPEC
motors (R = 0.6 ohm, L = 1.4 mH, Kt = Ke = 0.056, rotor 3.66e-5 kg m^2, gear 100) driven by
voltage, LuGre with the `stiff` set (sigma0 = 1e4 N m/rad, Fc = 0.285, Fs = 0.335 N m, vs = 1e-3
 rad/s, sigma1 critically damping the presliding, sigma2 = 0.3 as damping). The masses are close
to the paper arm's, not fitted: this measures cost per step, not accuracy.
"""

import time

import mujoco

XML = """
<mujoco>
  <option timestep="{dt}" integrator="{integrator}" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.05" mass="7.0"/>
      <body name="link2" pos="1 0 0">
        <joint name="q2" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04" mass="1.26"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <dcmotor joint="q1" gear="100" resistance="0.6" motorconst="0.056 0.056" armature="3.66e-5"
             inductance="1.4e-3 0" lugre="1e4 600 {fc} {fs} 0.001" damping="0.3"/>
    <dcmotor joint="q2" gear="100" resistance="0.6" motorconst="0.056 0.056" armature="3.66e-5"
             inductance="1.4e-3 0" lugre="1e4 160 {fc} {fs} 0.001" damping="0.3"/>
  </actuator>
</mujoco>
"""


def time_per_step(integrator, dt, steps=100_000, lugre=True):
    xml = XML.format(dt=dt, integrator=integrator, fc=0.285, fs=0.335)
    if not lugre:
        xml = xml.replace('lugre="1e4 600 0.285 0.335 0.001"', "").replace(
            'lugre="1e4 160 0.285 0.335 0.001"', ""
        )
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, 0.6]
    d.ctrl[:] = [6.0, -3.0]
    mujoco.mj_step(m, d, nstep=8000)  # warm up, 0.1 s at 12.5 us
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    t = (time.perf_counter() - t0) / steps
    stable = all(abs(x) < 1e3 for x in d.qvel)
    return t, m.na, stable


if __name__ == "__main__":
    print(f"MuJoCo {mujoco.__version__}")
    for integrator, dt, lugre in [
        ("RK4", 12.5e-6, True),
        ("RK4", 12.5e-6, False),
        ("implicitfast", 12.5e-6, True),
        ("implicitfast", 50e-6, True),
    ]:
        per_step, na, stable = time_per_step(integrator, dt, lugre=lugre)
        per_tick = per_step * 50e-6 / dt
        print(
            f"{integrator:>12} dt {dt * 1e6:5.1f} us, LuGre {'on ' if lugre else 'off'} ({na} activations): "
            f"{per_step * 1e9:6.0f} ns/step, {per_tick * 1e9:6.0f} ns per 50 us tick, "
            f"{'stable' if stable else 'UNSTABLE'}"
        )
