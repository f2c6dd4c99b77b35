"""Reduction of a motion by SVD/PCA (thesis 4.2.2, 5.4.6).

Modules, and the names a user imports from them:

- ``svd``    SVD/PCA of a motion's samples, the rank chosen by an energy threshold: ``principal_basis``
- ``basis``  the basis artefact: ``MotionBasis``
"""
__all__ = ["basis", "svd"]
