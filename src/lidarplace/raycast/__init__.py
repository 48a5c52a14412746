"""Ray casting against the vehicle, and a mounted sensor set's view of the test-cylinder wall.

Two Embree back ends sit behind one small interface, :class:`RayCaster` (:mod:`.base`):

* ``mitsuba`` (:mod:`.mitsuba`): Mitsuba 3's ``llvm_ad_rgb`` variant (Embree, packets, all cores).
  Its :meth:`MitsubaCaster.visibility` runs one fused Dr.Jit kernel per sensor model: ray
  directions, the analytic wall hit, the other sensors' bodies, the vehicle any-hit test and the
  scatter into cells.
* ``embreex`` (:mod:`.embree`): the embreex binding (one core), with the same geometry done in
  float64 NumPy (:func:`visibility_numpy`); also the reference the fused kernel is tested against.

The sensors' bodies, in NumPy and for the kernel, are in :mod:`.bodies`; which back end is used and
the shared scenes in :mod:`.scenes`: ``backend="auto"`` takes Mitsuba when it loads (it needs the
system libLLVM), else embreex; the ``LIDARPLACE_BACKEND`` environment variable overrides ``auto``.
"""

from .base import EmptyCaster, RayCaster, SensorPose, channel_window, enclosed, visibility_numpy
from .bodies import body_blocks, shadowed_rays
from .embree import EmbreexCaster
from .mitsuba import MitsubaCaster
from .scenes import BACKENDS, available_backend, caster_for, clear_scenes, make_caster

__all__ = [
    "BACKENDS", "EmbreexCaster", "EmptyCaster", "MitsubaCaster", "RayCaster", "SensorPose", "available_backend",
    "body_blocks", "caster_for", "channel_window", "clear_scenes", "enclosed", "make_caster", "shadowed_rays",
    "visibility_numpy",
]
