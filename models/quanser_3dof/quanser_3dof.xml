<mujoco model="quanser_3dof">
  <!-- Quanser 3-DOF helicopter (travel, pitch, roll). Every number that comes from the course
       report's Table 1 / eqs. 9-12 is written here as heli-mj's nominal build computes it from
       heli_mj/plant/params.py; tests/test_model.py checks that this file equals that build.
       Frames: z up; the boom points along +x to the heli. Travel is positive counter-clockwise
       seen from above; pitch positive heli end up (axis -y); roll positive counter-clockwise as
       seen from the pedestal looking out along the boom (axis -x), which raises rotor_front (-y)
       and tilts the thrust towards +y, the direction of positive travel at the heli end. -->
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <!-- A diverging run must show as NaN (and be stopped by heli-mj), never as a silent reset.
         Collision detection is off: the hardware stops (joint limits) keep the heli and the
         counterweight more than 0.25 m above the floor, so no contact can occur, and the
         broadphase alone would cost ~40 % of every step. The collision geoms (group 3) stay
         for users who enable contacts. -->
    <flag autoreset="disable" contact="disable"/>
  </option>

  <default>
    <default class="quanser_3dof">
      <joint damping="0" armature="0" frictionloss="0"/>
      <site size="0.01" rgba="1 0.4 0 1" group="4"/>
      <general dyntype="filterexact" dynprm="0.1666666667" gaintype="fixed" gainprm="0.3825"
        biastype="none" ctrlrange="-24 24" gear="0 0 1 0 0 0"/>
      <default class="visual">
        <geom type="capsule" contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="pedestal" rgba="0.25 0.25 0.28 1"/>
    <material name="aluminium" rgba="0.72 0.74 0.78 1"/>
    <material name="counterweight" rgba="0.15 0.15 0.15 1"/>
    <material name="body" rgba="0.9 0.55 0.1 1"/>
    <material name="rotor" rgba="0.1 0.1 0.12 0.85"/>
  </asset>

  <worldbody>
    <body name="pedestal" childclass="quanser_3dof">
      <geom class="visual" type="cylinder" size="0.15 0.015" pos="0 0 0.015" material="pedestal"/>
      <geom class="visual" type="cylinder" size="0.025 0.27" pos="0 0 0.3" material="pedestal"/>
      <body name="yoke" pos="0 0 0.6">
        <inertial pos="0 0 0" mass="0.3" diaginertia="0.002 0.002 0.004"/>
        <joint name="travel" type="hinge" axis="0 0 1"/>
        <geom class="visual" type="box" size="0.03 0.05 0.008" pos="0 0 -0.03" material="aluminium"/>
        <geom class="visual" type="box" size="0.03 0.006 0.03" pos="0 0.045 -0.005" material="aluminium"/>
        <geom class="visual" type="box" size="0.03 0.006 0.03" pos="0 -0.045 -0.005" material="aluminium"/>
        <camera name="tracking" pos="-0.35 -1.9 0.45" xyaxes="1 -0.18 0 0.04 0.2 1" fovy="45"/>
        <body name="boom">
          <inertial pos="-0.3049080741 0 -0.01681705091" mass="2.42" diaginertia="0.03 0.1953723726 0.1700751806"/>
          <joint name="pitch" type="hinge" axis="0 -1 0" range="-0.4799655443 0.6283185307" damping="0.5"/>
          <geom class="visual" fromto="-0.46 0 0 0.62 0 0" size="0.012" material="aluminium"/>
          <geom class="visual" type="cylinder" fromto="0 -0.04 0 0 0.04 0" size="0.02" material="aluminium"/>
          <geom class="visual" type="box" size="0.05 0.04 0.09" pos="-0.43 0 -0.03" material="counterweight"/>
          <geom class="collision" type="box" size="0.05 0.04 0.09" pos="-0.43 0 -0.03"/>
          <body name="heli" pos="0.66 0 0">
            <inertial pos="0 0 -0.004" mass="1.15" diaginertia="0.0359816 0.008 0.03"/>
            <joint name="roll" type="hinge" axis="-1 0 0" range="-0.5585053606 0.5585053606" damping="0.11"/>
            <geom class="visual" type="box" size="0.05 0.19 0.015" pos="0 0 -0.02" material="body"/>
            <geom class="visual" type="cylinder" size="0.03 0.04" pos="0 0.177 0.02" material="body"/>
            <geom class="visual" type="cylinder" size="0.03 0.04" pos="0 -0.177 0.02" material="body"/>
            <geom class="visual" type="cylinder" size="0.1 0.004" pos="0 0.177 0.065" material="rotor"/>
            <geom class="visual" type="cylinder" size="0.1 0.004" pos="0 -0.177 0.065" material="rotor"/>
            <geom class="collision" type="box" size="0.05 0.19 0.04" pos="0 0 0"/>
            <site name="rotor_front" pos="0 -0.177 0"/>
            <site name="rotor_back" pos="0 0.177 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Each rotor: control = motor voltage (V); activation = the rotor speed in volts,
         omega / (k/a), with omega_dot = -a omega + k V (time constant 1/a); thrust along the
         heli's up axis, F = K_tau omega. -->
    <general name="rotor_front" class="quanser_3dof" site="rotor_front"/>
    <general name="rotor_back" class="quanser_3dof" site="rotor_back"/>
    <!-- The report's K_v thrust loss (eqs. 5-6): F_front -= K_v psi_dot. MuJoCo has no element
         whose force depends on another joint's velocity, so its control is the travel rate,
         set by heli_mj.plant.model.step (and heli_mj.sim.engine) before every step (and by the chain rule in heli_mj.linear.linearize). -->
    <general name="travel_rate_loss" site="rotor_front" dyntype="none" gaintype="fixed" gainprm="-0.002590141746"
      biastype="none" ctrllimited="false" gear="0 0 1 0 0 0"/>
  </actuator>

  <sensor>
    <jointpos name="travel" joint="travel"/>
    <jointpos name="pitch" joint="pitch"/>
    <jointpos name="roll" joint="roll"/>
    <jointlimitfrc name="pitch_stop" joint="pitch"/>
    <jointlimitfrc name="roll_stop" joint="roll"/>
  </sensor>

  <keyframe>
    <!-- Level trimmed hover: theta = phi = 0, each rotor at V_coll0 / 2. -->
    <key name="hover" qpos="0 0 0" qvel="0 0 0" act="0.410400752 0.410400752" ctrl="0.410400752 0.410400752 0"/>
  </keyframe>
</mujoco>
