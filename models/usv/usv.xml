<!-- A small catamaran USV after Fossen's Otter (Fossen 2021; PythonVehicleSimulator otter.py).
     Parameters and sources: README.md beside this file. Body frame FLU, origin at Otter's CO
     (midships, centre line, still waterline); the CG is 0.2 m forward of it and 0.2 m above. It floats through usvauv_mj/hydro (buoyancy summed over columns submerged to the
     local surface eta(x, y, t)); the model itself adds no fluid forces (density = viscosity = 0). -->
<mujoco model="otter_usv">
  <compiler angle="radian" autolimits="true" meshdir="assets"/>
  <option timestep="0.01" density="0" viscosity="0" integrator="implicitfast"/>

  <default>
    <default class="usv">
      <default class="usv_visual">
        <!-- Visual only: no collision, no mass (density 0, explicit <inertial>; tested). -->
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" material="usv_hull"/>
      </default>
      <default class="usv_collision">
        <geom type="box" group="3" density="0" contype="1" conaffinity="1"/>
      </default>
      <default class="usv_thruster">
        <!-- Fossen's Otter propellers (otter.py): ctrl = commanded shaft speed n_c (rad/s),
             act = shaft speed n with T_n = 0.1 s (filterexact), thrust k n|n| with
             k_pos = 0.01108, k_neg = 0.006445 N s^2 (native mjcb_act_gain, gainprm[9] = tag,
             usvauv_mj/control/actuator_dynamics.py). Limits n_min, n_max give 66.7 / 119.7 N
             (bollard pull 13.6 / 24.4 kgf for the pair at g = 9.81). -->
        <general dyntype="filterexact" dynprm="0.1" gaintype="user"
                 gainprm="0.01108 0.006445 0 0 0 0 0 0 0 19022" ctrlrange="-101.73666550381692 103.93086427398005"
                 gear="1 0 0 0 0 0"/>
      </default>
      <site type="sphere" size="0.02" group="4" rgba="0.2 0.8 0.2 1"/>
    </default>
  </default>

  <asset>
    <!-- Colours after the Otter: signal-orange pontoons, a dark deck, white mast and GPS. -->
    <material name="usv_hull" rgba="0.95 0.42 0.08 1" specular="0.5" shininess="0.5"/>
    <material name="usv_deck" rgba="0.18 0.19 0.21 1" specular="0.2" shininess="0.2"/>
    <material name="usv_white" rgba="0.92 0.92 0.90 1" specular="0.4" shininess="0.4"/>
    <material name="usv_metal" rgba="0.55 0.56 0.58 1" specular="0.7" shininess="0.6"/>
    <material name="usv_usbl" rgba="0.95 0.80 0.10 1" specular="0.4" shininess="0.4"/>
    <mesh name="usv_pontoon" file="pontoon.obj"/>
  </asset>

  <worldbody>
    <body name="usv" pos="0 0 0" childclass="usv">
      <freejoint name="root"/>
      <!-- Otter (otter.py): m = 55 kg, CG r_g = (0.2, 0, -0.2) NED; inertia about the CG
           Ig_CG - m S(r_g)^2 with Ig_CG = m diag(R44^2, R55^2, R66^2), R44 = 0.4 B,
           R55 = R66 = 0.25 L (see usvauv_mj.hydro.params.otter_rigid_body; I_xz flips sign
           FRD -> FLU). -->
      <inertial pos="0.2 0 0.2" mass="55" fullinertia="12.46432 18.15 15.95 0 -2.2 0"/>
      <!-- Visuals: two 2.0 x 0.25 x 0.35 m pontoons (the collision envelope, bow at +x; the
           keel at the draft T = 0.134 m below the waterline), the deck with its electronics
           box, the GPS mast (antenna at the gps site), the USBL pole and transducer under the
           hull (at the usbl site) and the propeller pods under the keel, at the thruster
           sites' x and y (the thrust acts at the sites, on the waterline as in otter.py). -->
      <geom name="pontoon_left" class="usv_visual" type="mesh" mesh="usv_pontoon" pos="0 0.395 0.041"/>
      <geom name="pontoon_right" class="usv_visual" type="mesh" mesh="usv_pontoon" pos="0 -0.395 0.041"/>
      <geom name="deck" class="usv_visual" pos="-0.05 0 0.236" size="0.6 0.54 0.02" material="usv_deck"/>
      <geom name="electronics_box" class="usv_visual" pos="-0.15 0 0.326" size="0.25 0.2 0.07" material="usv_white"/>
      <geom name="hatch" class="usv_visual" pos="0.3 0 0.261" size="0.18 0.25 0.005" material="usv_metal"/>
      <geom name="gps_mast" class="usv_visual" type="cylinder" pos="0 0 0.4" size="0.015 0.145" material="usv_metal"/>
      <geom name="gps_antenna" class="usv_visual" type="cylinder" pos="0 0 0.55" size="0.06 0.012" material="usv_white"/>
      <geom name="usbl_pole" class="usv_visual" type="cylinder" pos="0 0 -0.012" size="0.02 0.248" material="usv_metal"/>
      <geom name="usbl_transducer" class="usv_visual" type="cylinder" pos="0 0 -0.3" size="0.05 0.04" material="usv_usbl"/>
      <geom name="strut_left" class="usv_visual" pos="-0.8 0.395 -0.17" size="0.04 0.01 0.045" material="usv_metal"/>
      <geom name="strut_right" class="usv_visual" pos="-0.8 -0.395 -0.17" size="0.04 0.01 0.045" material="usv_metal"/>
      <geom name="pod_left" class="usv_visual" type="capsule" pos="-0.8 0.395 -0.22" quat="0.70710678 0 0.70710678 0" size="0.04 0.08" material="usv_deck"/>
      <geom name="pod_right" class="usv_visual" type="capsule" pos="-0.8 -0.395 -0.22" quat="0.70710678 0 0.70710678 0" size="0.04 0.08" material="usv_deck"/>
      <geom name="prop_left" class="usv_visual" type="cylinder" pos="-0.92 0.395 -0.22" quat="0.70710678 0 0.70710678 0" size="0.09 0.006" material="usv_metal"/>
      <geom name="prop_right" class="usv_visual" type="cylinder" pos="-0.92 -0.395 -0.22" quat="0.70710678 0 0.70710678 0" size="0.09 0.006" material="usv_metal"/>
      <!-- Following camera: its offset keeps a fixed world orientation (mode track), so the
           picture does not roll and pitch with the hull in a seaway. -->
      <camera name="track" mode="track" pos="-7 -5 4" xyaxes="0.581238 -0.813733 0 0.328 0.234 0.915"/>
      <geom name="collision_hull" class="usv_collision" pos="0 0 0.041" size="1.0 0.52 0.175"/>
      <site name="gps" pos="0 0 0.55"/>
      <!-- USBL transducer under the hull; 4 hydrophones at +-d/2 on x and y, d = 0.033 m. -->
      <site name="usbl" pos="0 0 -0.3" type="cylinder" size="0.03 0.02"/>
      <site name="usbl_h0" pos="0.0165 0 -0.31" size="0.004"/>
      <site name="usbl_h1" pos="-0.0165 0 -0.31" size="0.004"/>
      <site name="usbl_h2" pos="0 0.0165 -0.31" size="0.004"/>
      <site name="usbl_h3" pos="0 -0.0165 -0.31" size="0.004"/>
      <site name="imu" type="box" size="0.01 0.01 0.01"/>
      <site name="thr0" pos="-0.8 0.395 0" type="box" size="0.06 0.05 0.05" quat="1 0 0 0"/>
      <site name="thr1" pos="-0.8 -0.395 0" type="box" size="0.06 0.05 0.05" quat="1 0 0 0"/>
    </body>
  </worldbody>

  <actuator>
    <general name="thr0" class="usv_thruster" site="thr0"/>
    <general name="thr1" class="usv_thruster" site="thr1"/>
  </actuator>

  <sensor>
    <framepos name="gps" objtype="site" objname="gps"/>
    <framequat name="attitude" objtype="site" objname="imu"/>
    <gyro name="gyro" site="imu"/>
  </sensor>
</mujoco>
