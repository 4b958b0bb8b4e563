"""Gymnasium environment ids of envcomplex (``ComplexityHighway-v0`` and friends).

The ids are registered here once the ComplexityHighway wrapper exists; importing this
package is how users make them available to ``gym.make``.
"""
