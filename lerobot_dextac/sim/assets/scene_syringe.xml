<!--
  DexTac syringe-injection scene: the GX11 hand palm-up on a stand, a fixed RGB camera beside it.
  The syringe (size-dependent) is added by lerobot_dextac/sim/scene.py through mujoco.MjSpec.
  Timestep 1/480 s = 16 physics substeps per 30 Hz control step. Friction: elliptic cone, impratio 1000,
  no noslip pass, chosen by sim/contact_check.py (docs/physics.md, "Contact settings"): the pad on the
  thumb rest sticks below atan(mu), slides within 0.2 degrees above it and creeps 0.04 mm in 10 s at 80 %
  of the friction limit. At impratio 10 it crept 4.4 mm and slid 4.5 degrees early; the noslip pass does
  nothing for the pad's condim-4 contacts (MuJoCo 4.2); impratio costs no step time.
  Coarse sphere/capsule tessellation halves the software-GL render at 96x128.
-->
<mujoco model="dextac_syringe_scene">
  <include file="gx11_hand.xml"/>

  <option timestep="0.0020833333" integrator="implicitfast" cone="elliptic" impratio="1000"
          gravity="0 0 -9.81"/>

  <visual>
    <quality offsamples="0" shadowsize="0" numslices="12" numstacks="6" numquads="1"/>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.30 0.32 0.35" rgb2="0.36 0.38 0.41"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" size="0.5 0.5 0.01" pos="0 0 -0.06" material="grid" contype="0" conaffinity="0"/>
    <geom name="stand" type="box" size="0.05 0.06 0.025" pos="0 0.045 -0.04" rgba="0.2 0.2 0.22 1"
          contype="0" conaffinity="0"/>
    <!-- Fixed RGB camera beside the hand (the paper's RealSense D435i), looking at the grasp region. -->
    <camera name="fixed_rgb" mode="fixed" pos="0.22 0.20 0.17" xyaxes="-0.414 0.910 0.000 -0.377 -0.171 0.910" fovy="42"/>
  </worldbody>
</mujoco>
