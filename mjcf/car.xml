<!--
  The 7-DOF full car of Li & Sandu (2007), docs/model.md §2, as a MuJoCo tree.

  Degrees of freedom (and nothing else): heave, pitch, roll of the sprung mass
  at its centre of mass, and the vertical travel of the four unsprung masses
  on suspension slides. See README.md for the table of joints, where every
  number comes from, and how the preload, the MR damper and the forward motion
  map onto MuJoCo.

  Numbers are the defaults of docs/model.md §8 (light cargo); the function
  terramech.vehicle.model.apply_vehicle rewrites them, by name, for any Vehicle.
  There are no MuJoCo contacts: the tire force comes from the wheel-soil model
  in Python (terramech.vehicle.coupling) as a vertical world force on each wheel body.
-->
<mujoco model="terramech_car">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>

  <!-- 1 ms step (docs/model.md §8). No contacts at all: the heightfield
       is drawn, not collided with. Euler integrates the joint damping
       implicitly; mj_step1 / mj_step2 need a non-RK4 integrator. -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler">
    <flag contact="disable"/>
  </option>

  <!-- Seven DOF and no contacts need little scratch memory: a small arena
       keeps each of many model copies light (the default is 13 MB). -->
  <!-- nuserdata: the compiled coupling's per-copy context (its marker, the
       copy, its batch, its calls: terramech/vehicle/_callback_kernel.py). -->
  <size memory="512K" nuserdata="5"/>

  <statistic center="0 0 0.8" extent="4" meansize="0.3"/>

  <default>
    <default class="car">
      <!-- Every geom is a massless visual: the masses and inertias come from
           explicit <inertial> elements only (inertiafromgeom="false"). -->
      <geom contype="0" conaffinity="0" group="2" density="0"/>
      <default class="body_panel">
        <geom type="box" material="paint"/>
      </default>
      <default class="glass">
        <geom type="box" material="glass"/>
      </default>
      <default class="lamp">
        <geom type="box" size="0.02 0.12 0.06" material="lamp"/>
      </default>
      <default class="tire">
        <!-- R = 0.5 m, width b = 0.15 m (docs/model.md §3 and §8); drawn
             only: the wheel-soil model takes R and b from terramech.Tire. -->
        <geom type="cylinder" size="0.5 0.075" zaxis="0 1 0" material="rubber"/>
      </default>
      <default class="hub">
        <geom type="cylinder" size="0.26 0.08" zaxis="0 1 0" material="steel"/>
      </default>
      <default class="strut">
        <geom type="capsule" size="0.035" material="steel"/>
      </default>
      <default class="chassis_dof">
        <!-- Heave, pitch and roll carry no spring, damper or limit. -->
        <joint limited="false" armature="0" damping="0" stiffness="0"/>
      </default>
      <default class="suspension">
        <!-- Slide along the chassis z axis; q is the compression u from the
             static state (q > 0: the wheel moves up towards the body). The
             cubic spring F0 + k2 u + k3 u^3 is MuJoCo's polynomial spring
             -(p1 x + p2 x^2 + p3 x^3), x = q - springref, with
             springref = -u_f (k2 u_f + k3 u_f^3 = F0): README.md, "Preload".
             Linear damping c = 3000 N s/m. -->
        <joint type="slide" axis="0 0 1" limited="false" armature="0" damping="3000"/>
        <default class="front_suspension">
          <!-- F0 = 1600 * 9.81 * 1.4 / (2 * 2.6) = 4225.846 N; u_f = 0.0956981 m -->
          <joint stiffness="62474.3547966 -287094.173382 1000000"
                 springref="-0.0956980577940"/>
        </default>
        <default class="rear_suspension">
          <!-- F0 = 1600 * 9.81 * 1.2 / (2 * 2.6) = 3622.154 N; u_f = 0.0855813 m -->
          <joint stiffness="56972.4524416 -256743.758103 1000000"
                 springref="-0.0855812527010"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="paint" rgba="0.78 0.36 0.12 1" specular="0.4" shininess="0.5"/>
    <material name="trim" rgba="0.15 0.15 0.16 1" specular="0.2"/>
    <material name="glass" rgba="0.12 0.16 0.2 0.85" specular="0.9" shininess="0.9"/>
    <material name="lamp" rgba="1 0.95 0.75 1" emission="0.6"/>
    <material name="rubber" rgba="0.07 0.07 0.07 1" specular="0.05"/>
    <material name="steel" rgba="0.6 0.62 0.65 1" specular="0.6" shininess="0.6"/>
  </asset>

  <worldbody>
    <!-- The carrier places the car along the terrain for drawing. It is a
         mocap body (no degree of freedom): the physics runs in the car's own
         frame with the carrier at the origin, the wheels reading the terrain
         at x0 + v t + x_i; a replay or a viewer sets its x to x0 + v t
         (terramech.vehicle.model.place_car). A translation changes no dynamics. -->
    <body name="carrier" mocap="true">
      <!-- The sprung mass. Its origin is the centre of mass; with the joint
           refs below, qpos(heave) is the absolute height z2 of the centre of
           mass [m]. Joint order: heave, pitch, roll. -->
      <body name="chassis" pos="0 0 0.5" childclass="car">
        <joint name="heave" class="chassis_dof" type="slide" axis="0 0 1" ref="0.5"/>
        <!-- Pitch about +y: positive is nose down. Roll about +x: positive is
             left side up (docs/model.md §1). -->
        <joint name="pitch" class="chassis_dof" type="hinge" axis="0 1 0"/>
        <joint name="roll" class="chassis_dof" type="hinge" axis="1 0 0"/>
        <!-- m2 = 1600 kg, J2x = 600, J2y = 2400 kg m^2 (docs/model.md §8).
             The yaw inertia is no degree of freedom; 2800 kg m^2 satisfies
             the triangle inequality. Cargo is added to the mass only. -->
        <inertial pos="0 0 0" mass="1600" diaginertia="600 2400 2800"/>

        <!-- Visuals: the body is drawn above the centre of mass (the pitch and
             roll axes sit at wheel-centre height; MUJOCO.md). -->
        <geom name="hull" class="body_panel" pos="-0.05 0 0.38" size="2.05 0.82 0.26"/>
        <geom name="bonnet" class="body_panel" pos="1.45 0 0.68" size="0.55 0.78 0.05"/>
        <geom name="cabin" class="body_panel" pos="0.05 0 0.92" size="0.75 0.8 0.3"/>
        <geom name="windscreen" class="glass" pos="0.82 0 0.92" size="0.02 0.74 0.25"/>
        <geom name="window_left" class="glass" pos="0.05 0.805 0.98" size="0.68 0.01 0.2"/>
        <geom name="window_right" class="glass" pos="0.05 -0.805 0.98" size="0.68 0.01 0.2"/>
        <geom name="bed" class="body_panel" pos="-1.4 0 0.66" size="0.7 0.82 0.02" material="trim"/>
        <geom name="bumper_front" class="body_panel" pos="2.05 0 0.22" size="0.06 0.84 0.08" material="trim"/>
        <geom name="bumper_rear" class="body_panel" pos="-2.15 0 0.22" size="0.06 0.84 0.08" material="trim"/>
        <geom name="headlamp_left" class="lamp" pos="2.01 0.6 0.5"/>
        <geom name="headlamp_right" class="lamp" pos="2.01 -0.6 0.5"/>

        <!-- Cameras: a chase view and a side view follow the car's centre of
             mass (trackcom: fixed orientation), a close view of the
             front-left tire moves with the body. -->
        <camera name="chase" mode="trackcom" pos="-7 -3 2.5" xyaxes="3 -7 0 14 6 58"/>
        <camera name="side" mode="trackcom" pos="0 -8 0.8" xyaxes="1 0 0 0 0 1"/>
        <camera name="close_fl" mode="track" pos="1.2 2.6 0.25" xyaxes="-1 0 0 0 -0.15 1"/>

        <!-- The unsprung masses. Their origins (the wheel centres) are at the
             height of the pitch and roll axes: lower origins would make the
             slides tilt and the wheels swing, couplings the 7-DOF equations
             lack (MUJOCO.md). Corners: front x = +a = 1.2, rear x = -b =
             -1.4, left y = +B/2 = 0.8, right y = -0.8. -->
        <body name="wheel_fl" pos="1.2 0.8 0">
          <joint name="suspension_fl" class="front_suspension"/>
          <!-- m1 = 60 kg at the wheel centre; no rotational inertia in the 7-DOF
               model: a token 1e-3 kg m^2 adds under 2e-6 of J2x. -->
          <inertial pos="0 0 0" mass="60" diaginertia="0.001 0.001 0.001"/>
          <geom name="tire_fl" class="tire"/>
          <geom name="hub_fl" class="hub"/>
          <geom name="strut_fl" class="strut" fromto="0 -0.12 0 0 -0.12 0.4"/>
        </body>
        <body name="wheel_fr" pos="1.2 -0.8 0">
          <joint name="suspension_fr" class="front_suspension"/>
          <inertial pos="0 0 0" mass="60" diaginertia="0.001 0.001 0.001"/>
          <geom name="tire_fr" class="tire"/>
          <geom name="hub_fr" class="hub"/>
          <geom name="strut_fr" class="strut" fromto="0 0.12 0 0 0.12 0.4"/>
        </body>
        <body name="wheel_rl" pos="-1.4 0.8 0">
          <joint name="suspension_rl" class="rear_suspension"/>
          <inertial pos="0 0 0" mass="60" diaginertia="0.001 0.001 0.001"/>
          <geom name="tire_rl" class="tire"/>
          <geom name="hub_rl" class="hub"/>
          <geom name="strut_rl" class="strut" fromto="0 -0.12 0 0 -0.12 0.4"/>
        </body>
        <body name="wheel_rr" pos="-1.4 -0.8 0">
          <joint name="suspension_rr" class="rear_suspension"/>
          <inertial pos="0 0 0" mass="60" diaginertia="0.001 0.001 0.001"/>
          <geom name="tire_rr" class="tire"/>
          <geom name="hub_rr" class="hub"/>
          <geom name="strut_rr" class="strut" fromto="0 0.12 0 0 0.12 0.4"/>
        </body>
      </body>
    </body>
  </worldbody>

  <keyframe>
    <!-- Static equilibrium of the default (light-cargo) car on hard flat
         ground at z = 0: tire loads F0 + m1 g = 4814.45 N (front) and
         4210.75 N (rear) deflect the k1 = 250 kN/m tires to wheel-centre
         heights 0.480742 and 0.483157 m; the springs sit at their static
         compression (q = 0). qpos: heave [m], pitch, roll [rad], then the
         four suspension compressions [m] FL, FR, RL, RR. -->
    <key name="home" qpos="0.481856724260 0.000928757530 0 0 0 0 0" mpos="0 0 0"/>
  </keyframe>
</mujoco>
