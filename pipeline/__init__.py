"""Motion conversion: recorded motion on one body → feasible motion and attractor controller for another.

Subpackages, one concept each:

- ``engine``   staged, content-addressed, cached execution (the make-like core)
- ``mocap``    motion-capture importers and the human two-link model's angles
- ``robots``   robot models (URDF → Pinocchio), stance kinematics, contact and impact maps
- ``reduce``   SVD/PCA of a motion
- ``optimise`` trajectory transcription and solvers (SQP on ProxSuite QPs)
- ``field``    the trajectory-attractor feedback field u = h(x) (thesis ch. 2)
- ``sim``      closed-loop simulation: Pinocchio hybrid model and PyBullet
- ``report``   validation criteria, figures, Rerun recording, Markdown report
"""
