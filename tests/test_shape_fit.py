"""The registration's identity-space fit (:mod:`eri3d.meshes.shape_fit`) and the ICP's
pairing through the subdivided surface (:meth:`eri3d.meshes.register.Template.cage_offsets`):
a head the model's own targets make is found in its space and fitted to float noise; the
ICP leaves a template that already lies on the surface where it is."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from eri3d.faces import load_face_model
from eri3d.faces.regions import region_vertices
from eri3d.geometry import TexturedMesh
from eri3d.meshes.register import register_to_model, template_for_fit


@pytest.fixture(scope="module")
def model():
    return load_face_model()


def _moved(mesh: TexturedMesh, scale=1.3) -> TexturedMesh:
    """The mesh in another frame and unit: rotated, scaled, shifted."""
    rot = Rotation.from_euler("xyz", [8, -15, 4], degrees=True).as_matrix()
    v = scale * mesh.vertices @ rot.T + [0.1, -0.2, 0.05]
    return TexturedMesh(v, mesh.faces, mesh.uv, mesh.normals @ rot.T)


def _slip_mm(model, reg, inside) -> np.ndarray:
    """Mean distance (mm), over the mapped skin vertices in ``inside``, from where the
    registration puts each of a model-topology mesh's vertices to where it truly is (the
    same vertex), both on the default identity's surface."""
    ref = model.mesh("default", "neutral", subdivisions=reg.subdivisions, wrinkles=False)
    vm = reg.vertex_map
    ok = vm.mapped & reg.parts.skin & inside
    at = np.einsum("mk,mkc->mc", vm.bary[ok], ref.vertices[ref.faces[vm.face[ok]]])
    return float(np.mean(1000.0 * np.linalg.norm(at - ref.vertices[ok], axis=1)))


def test_the_cage_is_paired_through_its_surface_so_the_templates_own_surface_needs_no_motion(model):
    """The default identity at level 1 as the user's mesh, the identity fit off: every base
    vertex already has its point on the surface, so the ICP barely moves it (the residual
    is what the stiffness leaves at the mouth's and eyes' rims, a few hundredths of a mm)."""
    tpl = template_for_fit(model, "default", 1)
    assert np.abs(tpl.cage_offsets()).max() > 1e-4  # the cage lies off its Loop surface
    assert np.abs(template_for_fit(model, "default", 0).cage_offsets()).max() == 0.0
    head = model.mesh("default", "neutral", subdivisions=1, wrinkles=False)
    reg = register_to_model(model, _moved(head), model.landmark_indices, subdivisions=1, shape=False)
    r = reg.residual
    print(f"default at level 1, no identity fit: {r.rms_mm:.3f} mm RMS, deformation {r.deformation_rms_mm:.3f} mm")
    assert r.rms_mm < 0.05 and r.deformation_rms_mm < 0.3 and r.flipped == 0.0
    assert reg.shape is None


@pytest.mark.parametrize("identity", ["erik", "amara", "kenji"])
def test_the_identity_fit_pins_where_on_the_skin_a_builtin_head_is(model, identity):
    """A built-in identity's level-1 mesh in another frame, whose true correspondence is
    its own vertex order: with the identity fit kept, the registration's tangential slip
    in the smile's region falls from 0.7-1.1 mm mean to at most 0.12 mm (measured: erik
    0.70 -> 0.11, amara 0.83 -> 0.08, kenji 1.08 -> 0.06), and the fit lies on the skin."""
    head = _moved(model.mesh(identity, "neutral", subdivisions=1, wrinkles=False))
    inside = region_vertices(model, "smile", 1)
    plain = register_to_model(model, head, model.landmark_indices, subdivisions=1, shape=False)
    reg = register_to_model(model, head, model.landmark_indices, subdivisions=1)
    before, after = _slip_mm(model, plain, inside), _slip_mm(model, reg, inside)
    print(f"{identity}: slip {before:.3f} -> {after:.3f} mm; identity fit {reg.shape.rms_mm:.3f} mm")
    assert reg.shape is not None and reg.shape.rms_mm < 0.25
    assert after < 0.15 and after < 0.25 * before
    assert reg.residual.rms_mm < 0.1 and reg.residual.flipped == 0.0
