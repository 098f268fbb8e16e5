<!-- BlueROV2 Heavy-like AUV. Parameters and sources: README.md beside this file.
     Body frame: x forward, y left, z up (FLU); the body origin is the centre of gravity.
     All fluid forces (buoyancy, damping, added mass) belong to usvauv_mj/hydro: the model
     sets density = viscosity = 0 so that MuJoCo adds none of its own. -->
<mujoco model="bluerov2_heavy">
  <compiler angle="radian" autolimits="true" meshdir="assets"/>
  <option timestep="0.01" density="0" viscosity="0" integrator="implicitfast"/>

  <default>
    <default class="bluerov2">
      <default class="bluerov2_visual">
        <!-- Visual only: no collision (contype = conaffinity = 0), no mass (density 0; the body's
             <inertial> is explicit, so no geom enters the inertia either; tested). -->
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" material="bluerov2_black"/>
        <default class="bluerov2_tube">
          <!-- a cylinder's axis is z: this quat turns it onto the body's x axis -->
          <geom type="cylinder" quat="0.70710678 0 0.70710678 0"/>
        </default>
      </default>
      <default class="bluerov2_collision">
        <geom type="box" group="3" density="0" contype="1" conaffinity="1" friction="0.5 0.005 0.0001"/>
      </default>
      <default class="bluerov2_thruster">
        <!-- T200 at 16 V: 51.5 N forward, 40.2 N reverse (Blue Robotics T200 data).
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

  <asset>
    <!-- Colours after the BlueROV2 Heavy: black HDPE frame and thruster ducts, blue buoyancy
         foam, a clear acrylic electronics tube with an aluminium battery tube below. -->
    <material name="bluerov2_black" rgba="0.06 0.06 0.07 1" specular="0.3" shininess="0.3"/>
    <material name="bluerov2_foam" rgba="0.10 0.32 0.72 1" specular="0.1" shininess="0.1"/>
    <material name="bluerov2_acrylic" rgba="0.75 0.85 0.95 0.35" specular="0.9" shininess="0.9"/>
    <material name="bluerov2_alu" rgba="0.62 0.63 0.66 1" specular="0.8" shininess="0.6"/>
    <material name="bluerov2_board" rgba="0.10 0.45 0.20 1"/>
    <material name="bluerov2_lamp" rgba="1 0.97 0.85 1" emission="1"/>
    <material name="bluerov2_accent" rgba="0.95 0.75 0.10 1"/>
    <mesh name="bluerov2_t200" file="t200.obj"/>
  </asset>

  <worldbody>
    <body name="bluerov2" pos="0 0 -5" childclass="bluerov2">
      <freejoint name="root"/>
      <!-- von Benzon et al. 2022, Table 1: m = 13.5 kg, I = diag(0.26, 0.23, 0.37) kg m^2,
           r_G = 0; +0.235 kg trim ballast makes it neutral in sea water (rho V = 1025 * 0.0134). -->
      <inertial pos="0 0 0" mass="13.735" diaginertia="0.26 0.23 0.37"/>
      <!-- Visuals inside the 457 x 575 x 254 mm envelope (Blue Robotics, BlueROV2 Heavy
           technical details): two 12.7 mm HDPE side panels and four cross members (open
           frame), the buoyancy foam on top, the 4" electronics tube with its acrylic dome
           and the 3" battery tube below it, two lights, and a T200 on each thruster site
           (pose = the site's: the mesh's +x is the direction of positive thrust). -->
      <geom name="panel_left" class="bluerov2_visual" pos="0 0.165 0" size="0.2285 0.00635 0.127"/>
      <geom name="panel_right" class="bluerov2_visual" pos="0 -0.165 0" size="0.2285 0.00635 0.127"/>
      <geom name="bar_front_low" class="bluerov2_visual" pos="0.21 0 -0.115" size="0.012 0.159 0.012"/>
      <geom name="bar_rear_low" class="bluerov2_visual" pos="-0.21 0 -0.115" size="0.012 0.159 0.012"/>
      <geom name="bar_front_high" class="bluerov2_visual" pos="0.21 0 0.055" size="0.012 0.159 0.01"/>
      <geom name="bar_rear_high" class="bluerov2_visual" pos="-0.21 0 0.055" size="0.012 0.159 0.01"/>
      <geom name="buoyancy_block" class="bluerov2_visual" pos="0 0 0.0985" size="0.2 0.158 0.0285" material="bluerov2_foam"/>
      <geom name="electronics_tube" class="bluerov2_tube" pos="-0.005 0 0.005" size="0.057 0.135" material="bluerov2_acrylic"/>
      <geom name="electronics_tray" class="bluerov2_visual" pos="-0.005 0 0.005" size="0.12 0.038 0.006" material="bluerov2_board"/>
      <geom name="electronics_cap" class="bluerov2_tube" pos="-0.148 0 0.005" size="0.0585 0.012" material="bluerov2_alu"/>
      <geom name="dome_flange" class="bluerov2_tube" pos="0.136 0 0.005" size="0.0585 0.008" material="bluerov2_alu"/>
      <geom name="dome" class="bluerov2_visual" type="sphere" pos="0.144 0 0.005" size="0.05" material="bluerov2_acrylic"/>
      <geom name="camera_module" class="bluerov2_visual" pos="0.15 0 0.005" size="0.012 0.02 0.015"/>
      <geom name="battery_tube" class="bluerov2_tube" pos="0 0 -0.083" size="0.045 0.125" material="bluerov2_alu"/>
      <geom name="battery_cap_front" class="bluerov2_tube" pos="0.13 0 -0.083" size="0.046 0.008"/>
      <geom name="battery_cap_rear" class="bluerov2_tube" pos="-0.13 0 -0.083" size="0.046 0.008"/>
      <geom name="lamp_left" class="bluerov2_tube" pos="0.21 0.09 0.03" size="0.02 0.015" material="bluerov2_lamp"/>
      <geom name="lamp_right" class="bluerov2_tube" pos="0.21 -0.09 0.03" size="0.02 0.015" material="bluerov2_lamp"/>
      <geom name="usbl_puck" type="cylinder" class="bluerov2_visual" pos="0 0 0.142" size="0.02 0.015" material="bluerov2_accent"/>
      <geom name="duct0" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="0.156 -0.111 -0.085" quat="0.92387953 0 0 0.38268343"/>
      <geom name="duct1" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="0.156 0.111 -0.085" quat="0.92387953 0 0 -0.38268343"/>
      <geom name="duct2" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="-0.156 -0.111 -0.085" quat="0.38268343 0 0 0.92387953"/>
      <geom name="duct3" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="-0.156 0.111 -0.085" quat="0.38268343 0 0 -0.92387953"/>
      <geom name="duct4" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="0.12 -0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <geom name="duct5" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="0.12 0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <geom name="duct6" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="-0.12 -0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <geom name="duct7" class="bluerov2_visual" type="mesh" mesh="bluerov2_t200" pos="-0.12 0.218 0" quat="0.70710678 0 -0.70710678 0"/>
      <!-- Cameras: the forward camera in the dome, tilted 20 deg down (the BlueROV2's camera
           tilts +-90 deg on a servo: down, it sees the seabed 20 m below and the vehicles at
           its depth, and not its own frame), and a chase camera 1.5 m behind, 0.6 m up. -->
      <camera name="fpv" pos="0.16 0 0.005" xyaxes="0 -1 0 0.342020 0 0.939693" fovy="80"/>
      <camera name="track" pos="-1.5 0 0.6" xyaxes="0 -1 0 0.371391 0 0.928477" fovy="45"/>
      <light name="lamp" pos="0.22 0 0.03" dir="0.939693 0 -0.342020" cutoff="50" exponent="4" diffuse="0.6 0.6 0.55" specular="0.1 0.1 0.1" attenuation="1 0.02 0.002" castshadow="false"/>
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
