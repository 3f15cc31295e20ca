"""Which lighting terms a scene calls for, and the shader defines that compile exactly those."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

TERMS = ("ambient", "diffuse", "specular", "attenuation", "blend", "two_sided")


@dataclass(frozen=True)
class Effects:
    """The terms a frame simulates. Each is a define; a term that is off is not compiled."""

    ambient: bool = False
    diffuse: bool = True
    specular: bool = True
    attenuation: bool = False
    blend: bool = False
    two_sided: bool = False
    lights: int = 1

    def defines(self) -> dict:
        d = {"NUM_LIGHTS": self.lights}
        for term, define in (("ambient", "HAS_AMBIENT"), ("diffuse", "HAS_DIFFUSE"), ("specular", "HAS_SPECULAR"),
                             ("attenuation", "HAS_ATTENUATION"), ("two_sided", "TWO_SIDED")):
            if getattr(self, term):
                d[define] = 1
        return d

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t for t in TERMS if getattr(self, t))

    def label(self) -> str:
        return "+".join(self.names) + (f"+lights{self.lights}" if self.lights > 1 else "")

    def without(self, term: str) -> "Effects":
        if term not in TERMS:
            raise ValueError(f"unknown term {term!r}; one of {', '.join(TERMS)}")
        return replace(self, **{term: False})


def effects_for(scene, materials) -> Effects:
    """The terms that change the picture of these materials under this scene, and no others.

    ambient only where some Ca*La*Ka is non-zero; diffuse where some Cd*Kd is; specular where some Cs*Ks is;
    attenuation when the scene asks; blending when some material has opacity < 1; two-sided when asked.
    """
    ca, cd, cs = scene.coefficients
    ambient_light = np.asarray(scene.ambient, dtype=np.float64)
    lit = any(np.any(light.radiance > 0) for light in scene.lights)
    return Effects(
        ambient=any(np.any(ca * ambient_light * np.asarray(m.ka) > 0) for m in materials),
        diffuse=lit and any(np.any(cd * np.asarray(m.kd) > 0) for m in materials),
        specular=lit and any(np.any(cs * np.asarray(m.ks) > 0) for m in materials),
        attenuation=bool(scene.attenuation),
        blend=any(m.opacity < 1.0 for m in materials),
        two_sided=bool(scene.two_sided),
        lights=len(scene.lights),
    )
