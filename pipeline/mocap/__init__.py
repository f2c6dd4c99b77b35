"""Motion capture: recorded files → markers → the angles of a model, and the checks on them.

Modules, and the names a user imports from them:

- ``importer``        the joint-rotation importer interface and registry: ``MotionClip``, ``MotionImporter``,
  ``get_importer``, ``IMPORTERS``
- ``deepmimic``       DeepMimic clips: ``DeepMimicImporter``, ``locate_clip``, ``bundled_clips``
- ``marker_set``      the format-neutral marker artefact: ``MarkerTrajectories``
- ``marker_readers``  marker formats by name: ``read_markers``, ``MARKER_READERS``
- ``trc``             OpenSim's TRC markers: ``read_trc``, ``write_trc``
- ``c3d``             C3D markers (by ezc3d): ``read_c3d``, ``write_c3d``
- ``bvh``             BVH joint hierarchies as markers: ``read_bvh``, ``write_marker_bvh``
- ``force_plates``    OpenSim's ``.mot`` ground reactions: ``read_force_plates``, ``ForcePlates``
- ``gaps``            gaps found, filled up to a bound, or refused: ``fill_gaps``, ``find_gaps``
- ``markers``         the two-link model's virtual markers by forward kinematics in PyBullet:
  ``virtual_marker_set``, ``frame_markers``
- ``walk_frame``      recorded markers → the walk frame (x forward, z up, floor at 0): ``to_walk_frame``
- ``strides``         the stance foot, strides and heading from the feet: ``find_strides``, ``choose_stride``
- ``gait_events``     heel strikes, toe offs and each foot's contact: ``detect_gait_events``
- ``two_link``        frontal projection → θ1, θ2 and the stance: ``two_link_angles``, ``stance_agreement``
- ``fourier``         cycle closing, Fourier fit and resampling, switch instants: ``fit_fourier``, ``resample``,
  ``switch_times``
- ``human_torque``    the human two-link model's waist torque by inverse dynamics: ``human_waist_torque``
- ``motion``          the imported two-link motion artefact: ``HumanMotion``, ``MARKERS``
- ``planar_chain``    kinematics of the sagittal 7-link chain: ``ChainGeometry``, ``points``, ``points_jacobian``
- ``sagittal_ik``     markers → the 7-link chain's angles by least squares: ``solve_sagittal_ik``
- ``walk_cycle``      one stride of a walk as a closed cycle with its contact tracks: ``recorded_cycle``,
  ``RecordedCycle``
- ``grf_check``       the vertical floor force a walk implies against its force plates: ``compare_vertical_grf``
- ``moonwalk``        the thesis' moonwalk synthesised from a recorded stride on the robot's body:
  ``moonwalk_cycle``, ``MoonwalkSettings``
"""
__all__ = ["bvh", "c3d", "deepmimic", "force_plates", "fourier", "gait_events", "gaps", "grf_check",
           "human_torque", "importer", "marker_readers", "marker_set", "markers", "moonwalk", "motion", "planar_chain",
           "sagittal_ik", "strides", "trc", "two_link", "walk_cycle", "walk_frame"]
