import pytest

from mpsjax import Config, ConfigError, Params, Schemes, scenes, simulate


def test_negative_dx_names_the_field():
    with pytest.raises(ValueError, match="dx"):
        scenes.build("hydrostatic", dx=-0.01)


def test_radius_below_spacing_names_the_field():
    with pytest.raises(ConfigError) as err:
        Config(re_lap=0.9)
    assert err.value.field == "re_lap"


def test_dt_above_cfl_limit_names_the_field():
    scene = scenes.build("dam-break", dx=0.0146)
    with pytest.raises(ConfigError) as err:
        simulate(scene, Config(dt=0.01, t_end=0.01, output_every=0.01))
    assert err.value.field == "dt"


def test_negative_parameter_names_the_field():
    with pytest.raises(ConfigError) as err:
        Params(viscosity=-1.0)
    assert err.value.field == "params.viscosity"


@pytest.mark.parametrize("text,label", [
    ("none", "MPS"), ("all", "MPS-HS-HL-ECS-GC-DS-WEND"), ("MPS-HS-HL", "MPS-HS-HL"),
    ("HS,ECS,WEND", "MPS-HS-ECS-WEND"), ("mps-hs-hl-ecs-gc-ds", "MPS-HS-HL-ECS-GC-DS"),
    ("HS,WEND6", "MPS-HS-WEND6"), ("HS,HL,WEND4", "MPS-HS-HL-WEND4"),
])
def test_schemes_parse(text, label):
    assert Schemes.parse(text).label == label


def test_label_names_every_switch_that_differs_from_the_preset():
    s = Schemes.parse("MPS-HS-HL-ECS-GC-DS", gradient="midpoint", shifting=True, mixed_source=True,
                      clamp_negative=False, ds_form="velocity")
    assert s.preset == "MPS-HS-HL-ECS-GC-DS"
    assert s.label == ("MPS-HS-HL-ECS-GC-DS [gradient=midpoint, mixed_source, shifting, "
                       "no-clamp_negative, ds_form=velocity]")
    assert Schemes.parse("MPS-HS-HL-ECS-GC-DS").label == "MPS-HS-HL-ECS-GC-DS"


def test_old_run_files_midpoint_gradient_name_is_read():
    c = Config(schemes=Schemes(gradient="midpoint"))
    data = c.to_dict()
    data["schemes"]["gradient"] = "cmps"
    assert Config.from_dict(data) == c


def test_unknown_scheme_is_rejected():
    with pytest.raises(ConfigError, match="XYZ"):
        Schemes.parse("HS,XYZ")


def test_config_round_trips_through_json():
    c = Config(schemes=Schemes.parse("all"), dt=1e-3)
    import json

    assert Config.from_dict(json.loads(c.to_json())) == c


def test_auto_preconditioner_switches_to_multigrid_at_the_measured_crossover():
    from mpsjax.config import MULTIGRID_MIN_PARTICLES

    auto = Config()
    assert auto.for_particles(MULTIGRID_MIN_PARTICLES - 1).cg_preconditioner == "jacobi"
    assert auto.for_particles(MULTIGRID_MIN_PARTICLES).cg_preconditioner == "multigrid"
    assert Config(cg_preconditioner="multigrid").for_particles(10).cg_preconditioner == "multigrid"


def test_ec_preset_is_the_exact_projection():
    s = Schemes.parse("EC")
    assert (s.ppe, s.gradient, s.hs, s.clamp_negative, s.kernel) == ("projection", "variational", True, False, "wendland")
    assert s.label == "EC"
    assert Schemes.parse("ec", collision=False).label == "EC [no-collision]"  # a changed switch is named


def test_projection_requires_its_adjoint_gradient():
    with pytest.raises(ConfigError) as err:
        Schemes(hs=True, ppe="projection")
    assert err.value.field == "schemes.gradient"
    with pytest.raises(ConfigError) as err:
        Schemes(hs=True, ppe="projection", gradient="variational", gc=True)
    assert err.value.field == "schemes.gc"


def test_scheme_list_with_two_kernels_is_rejected():
    with pytest.raises(ConfigError, match="more than one kernel"):
        Schemes.parse("HS,WEND,WEND6")


def test_ec_with_another_kernel_says_so_in_its_label():
    assert Schemes.parse("EC", kernel="wendland6").label == "EC [kernel=wendland6]"


def test_a_scene_without_a_step_needs_an_explicit_dt():
    import dataclasses

    scene = dataclasses.replace(scenes.hydrostatic(dx=0.04), defaults={})
    with pytest.raises(ConfigError, match="dt"):
        Config().for_scene(scene)
    assert Config(dt=1e-3).for_scene(scene).dt == 1e-3
