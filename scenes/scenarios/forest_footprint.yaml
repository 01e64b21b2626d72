# forest_porous.yaml's trail loop with the beam footprint and dual returns (sim/include/kf/sim/footprint.hpp): each
# pixel cast as 7 sub-rays over the OS1-128's Gaussian beam (0.18 deg FWHM divergence, 10 mm aperture), its returns
# formed from the sub-ray hits, the second-strongest return written beside the first (scans/*.pcd range2 and
# friends, metadata.json udp_profile_lidar RNG19_RFL8_SIG16_NIR16_DUAL, /ouster/points2 in a bag). The odometry
# reads the first returns only. Delete the footprint block for the same drive with one centre ray per pixel.
name: forest_footprint
seed: 1
duration: 30
scene:
  type: forest
  forest:
    extent: 80
    loop_radius: 25
    trail_width: 3.0
    tree_density: 0.04
    undergrowth_density: 0.02
    rock_density: 0.005
    terrain_amplitude: 1.5
    terrain_wavelength: 25
    crowns: {model: porous, plant_area_density: 1.0, leaf_angle: spherical}
vehicle:
  speed: 2.0
  route_mode: scene
lidar:
  model: os1-128
  columns: 1024
  rate_hz: 10
  footprint: {sub_rays: 7, aperture_mm: 10, dual_returns: true, min_separation_m: 1.0}
strategies:
  - {name: dlio, odometry: {keyframe_policy: dlio_adaptive, submap_policy: dlio}}
  - {name: alg1, odometry: {keyframe_policy: descriptor, submap_policy: dlio}}
