"""The exact catalogue problems the accuracy tests share: (label, scene builder, the pressure's
name, its exact value), for ``pytest.mark.parametrize("label,scene,name,exact", CASES)``."""

import math

import lisfem
from lisfem.exact import reference

CASES = [
    ("circle", lambda: lisfem.free_bubble("string", volume=math.pi, resolution=16),
     "pressure_bubble", reference.circle_exact(math.pi).pressure),
    ("cap_2d", lambda: lisfem.sessile_drop("string", volume=1.0, theta_young=1.0,
                                           resolution=16),
     "pressure_drop", reference.cap_2d_exact(1.0, 1.0).pressure),
    ("sphere", lambda: lisfem.free_bubble("axisymmetric", volume=1.0, resolution=16),
     "pressure_bubble", reference.sphere_exact(1.0).pressure),
    ("cap_3d", lambda: lisfem.sessile_drop("axisymmetric", volume=1.0, theta_young=1.0,
                                           resolution=16),
     "pressure_drop", reference.cap_3d_exact(1.0, 1.0).pressure),
]
