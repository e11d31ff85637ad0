"""The elastic energy stored in a state's contacts (numpy; for the energy ledger and tests)."""

from __future__ import annotations

import numpy as np

from tmill.engine.spec import Spec
from tmill.frame import DRUM, LIFTER_BASE, Contacts
from tmill.scene import Scene
from tmill.scene.lifters import lifter_outlines, signed_distance
from tmill.scene.liner import liner_contacts, liner_outline, rotated, slot_of


def elastic_energy(scene: Scene, spec: Spec, s: dict[str, np.ndarray], c: Contacts,
                   springs: tuple[dict, np.ndarray] | None, theta: float = 0.0) -> float:
    """Energy in the contacts' normal springs (½Yξ², Hertz (2/5) k_n √R_eff ξ^{5/2}) and,
    for laws with history, in the tangential springs (½ k_t ξ_t², Hertz's scaled by
    √(ξ R_eff) as its force is), erg. ``s``: :meth:`Simulation.state`; ``c``: its contacts;
    ``springs``: :meth:`Simulation.springs` (laws with history; else None); ``theta``: the
    drum's angle (rad), where the lifter bars are."""
    contact = scene.contact
    pos, rad = s["position"], s["radius"]
    grain = c.j >= 0
    i, j = c.i[grain], c.j[grain]
    xi = [rad[i] + rad[j] - np.hypot(*(pos[i] - pos[j]).T)]
    reff = [rad[i] * rad[j] / (rad[i] + rad[j])]
    shear2 = []
    if springs is not None:
        pairs, walls = springs
        zero = np.zeros(2)
        found = (pairs.get((int(a), int(b)), zero) for a, b in zip(i, j, strict=True))
        shear2.append(np.array([float(h @ h) for h in found]))
    wi, wj = c.i[~grain], c.j[~grain]
    for code in np.unique(wj):
        sel = wi[wj == code]
        if code == DRUM and spec.has_liner:
            xi_l, hb = _liner_overlaps(scene, pos, rad, sel, theta)
            xi.append(xi_l)
            reff.append(rad[sel])  # flat segments, as the engine treats them
        elif code == DRUM:
            rd = scene.mill.radius
            xi.append(rad[sel] + np.hypot(*pos[sel].T) - rd)
            reff.append(rad[sel] * rd / (rd - rad[sel]))
            hb = 0
        elif code <= LIFTER_BASE:
            bar = lifter_outlines(scene.mill, theta)[LIFTER_BASE - int(code)]
            xi.append(rad[sel] - signed_distance(pos[sel], bar)[0])
            reff.append(rad[sel])  # bars are flat (their corners too, as the engine treats them)
            hb = spec.n_boundaries - 1
        else:
            k = -2 - int(code)
            wall = scene.walls[k]
            xi.append(rad[sel] - (pos[sel] - np.array(wall.point)) @ np.array(wall.normal))
            reff.append(rad[sel])
            hb = spec.drum_slots + k
        if springs is not None:
            shear2.append(np.sum(walls[sel, hb] ** 2, axis=1))
    x, r = np.concatenate(xi), np.concatenate(reff)
    k, kt = _spring_constants(scene, spec, c, s.get("species"))
    scale = np.sqrt(np.maximum(x, 0.0) * r) if contact.hertz else np.ones_like(x)
    if contact.hertz:
        total = float(np.sum(0.4 * k * np.sqrt(r) * np.maximum(x, 0.0) ** 2.5))
    else:
        total = float(np.sum(0.5 * k * x**2))
    if shear2:
        total += float(np.sum(0.5 * kt * scale * np.concatenate(shear2)))
    return total

def _liner_overlaps(scene: Scene, pos: np.ndarray, rad: np.ndarray, sel: np.ndarray,
                    theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Overlaps (cm) and spring slots of the liner contacts of the grains ``sel`` (one entry
    per contact row, the rows sorted by grain as the contact list is), by the engine's rule."""
    poly = liner_outline(scene.mill)
    grains = np.unique(sel)
    g, seg, ov, _q = liner_contacts(rotated(pos[grains], -theta), rad[grains], poly)
    if len(g) != len(sel):
        raise AssertionError(f"{len(sel)} liner contacts listed, {len(g)} found")
    return ov, slot_of(seg, len(poly))


def _spring_constants(scene: Scene, spec: Spec, c: Contacts, species: np.ndarray | None = None
                      ) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Y and k_t of each contact in elastic_energy's order (grain pairs, then the walls by
    code), or the scene's two constants with one material; ``species`` (N,) the grains'
    materials (default: the scene's, whose grains never changed)."""
    if not spec.species:
        return scene.contact.stiffness, scene.contact.kt
    table = np.array(spec.coeffs)
    m = spec.materials
    kind = scene.species_id if species is None else species
    grain = c.j >= 0
    pk = [kind[c.i[grain]] * m + kind[c.j[grain]]]
    wi, wj = c.i[~grain], c.j[~grain]
    pk += [kind[wi[wj == code]] * m + m - 1 for code in np.unique(wj)]
    rows = table[np.concatenate(pk)]
    return rows[:, 0], rows[:, 1]
