<!-- BlueROV2 Heavy-like AUV. Parameters and sources: README.md beside this file.
     Body frame: x forward, y left, z up (FLU); the body origin is the centre of gravity.
     All fluid forces (buoyancy, damping, added mass) belong to usvauv_mj/hydro: the model
     sets density = viscosity = 0 so that MuJoCo adds none of its own. -->
<mujoco model="bluerov2_heavy">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" density="0" viscosity="0" integrator="implicitfast"/>

  <default>
    <default class="bluerov2">
      <default class="bluerov2_visual">
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" rgba="0.15 0.15 0.18 1"/>
      </default>
      <default class="bluerov2_collision">
        <geom type="box" group="3" density="0" contype="1" conaffinity="1" friction="0.5 0.005 0.0001"/>
      </default>
      <default class="bluerov2_thruster">
        <!-- T200 at 16 V: 51.5 N forward, 40.2 N reverse (Blue Robotics T200 data, SPEC §3).
             ctrl is commanded thrust in newtons; the produced thrust follows von Benzon et al.
             2022 eq. 19, K(s) = (6136 s + 108700) / (s^3 + 89 s^2 + 9258 s + 108700), its
             zero-order hold at dt = 0.01 s in dynprm = [b1 b2 b3 a1 a2 a3 dt 0 0 tag]
             (native mjcb_act_dyn; rewritten for the model's timestep by
             usvauv_mj/control/actuator_dynamics.py:configure_model). -->
        <general dyntype="user" actdim="3" dynprm="0.230237845767 -0.0125260494468 -0.151057307389 -1.80455172127 1.28186196296 -0.410655752752 0.01 0 0 19022"
                 ctrlrange="-40.2 51.5" gear="1 0 0 0 0 0"/>
      </default>
      <site type="cylinder" size="0.045 0.025" group="4" rgba="0.9 0.5 0.1 1"/>
    </default>
  </default>

  <worldbody>
    <body name="bluerov2" pos="0 0 -5" childclass="bluerov2">
      <freejoint name="root"/>
      <!-- von Benzon et al. 2022, Table 1: m = 13.5 kg, I = diag(0.26, 0.23, 0.37) kg m^2,
           r_G = 0; +0.235 kg trim ballast makes it neutral in sea water (rho V = 1025 * 0.0134). -->
      <inertial pos="0 0 0" mass="13.735" diaginertia="0.26 0.23 0.37"/>
      <!-- 457 x 575 x 254 mm envelope (Blue Robotics BlueROV2 Heavy technical details). -->
      <geom name="frame" class="bluerov2_visual" size="0.2285 0.169 0.127"/>
      <geom name="buoyancy_block" class="bluerov2_visual" pos="0 0 0.09" size="0.2 0.16 0.035" rgba="0.85 0.85 0.85 1"/>
      <geom name="collision_hull" class="bluerov2_collision" size="0.2285 0.2875 0.127"/>
      <!-- Thrusters thr0..thr7 = t1..t8 of von Benzon et al. 2022 (Table A1, FRD -> FLU):
           site +x axis = direction of positive (forward) thrust. Must equal
           usvauv_mj.control.allocation.BLUEROV2_HEAVY_THRUSTERS (checked by a test). -->
      <site name="thr0" pos="0.156 -0.111 -0.085" quat="0.92387953 0 0 0.38268343"/>
      <site name="thr1" pos="0.156 0.111 -0.085" quat="0.92387953 0 0 -0.38268343"/>
      <site name="thr2" pos="-0.156 -0.111 -0.085" quat="0.38268343 0 0 0.92387953"/>
      <site name="thr3" pos="-0.156 0.111 -0.085" quat="0.38268343 0 0 -0.92387953"/>
      <site name="thr4" pos="0.12 -0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <site name="thr5" pos="0.12 0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <site name="thr6" pos="-0.12 -0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <site name="thr7" pos="-0.12 0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <site name="imu" type="box" size="0.01 0.01 0.01" group="4"/>
      <site name="usbl_transponder" pos="0 0 0.127" type="sphere" size="0.02" group="4"/>
    </body>
  </worldbody>

  <actuator>
    <general name="thr0" class="bluerov2_thruster" site="thr0"/>
    <general name="thr1" class="bluerov2_thruster" site="thr1"/>
    <general name="thr2" class="bluerov2_thruster" site="thr2"/>
    <general name="thr3" class="bluerov2_thruster" site="thr3"/>
    <general name="thr4" class="bluerov2_thruster" site="thr4"/>
    <general name="thr5" class="bluerov2_thruster" site="thr5"/>
    <general name="thr6" class="bluerov2_thruster" site="thr6"/>
    <general name="thr7" class="bluerov2_thruster" site="thr7"/>
  </actuator>

  <sensor>
    <framepos name="position" objtype="site" objname="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
    <velocimeter name="velocity" site="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>
</mujoco>
