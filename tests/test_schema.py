"""Tests of the SkinTransferAPI schema files and ``usd_skin_transfer.usd.schema``.

USD's schema registry is built once per process, so every case where the
import order matters runs in a fresh Python subprocess.
"""

import dataclasses
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt

REPO = Path(__file__).resolve().parents[1]
SCHEMAS = REPO / "schemas"

if importlib.util.find_spec("usd_skin_transfer") is None:  # plain `pytest` from a checkout
    sys.path.insert(0, str(REPO))

import usdbuild  # noqa: E402
from usd_skin_transfer.errors import InputError, SaveError, SchemaError, SettingsError  # noqa: E402
from usd_skin_transfer.settings import DEFAULT_SETTINGS  # noqa: E402
from usd_skin_transfer.usd import schema, schema_authoring, schema_definition  # noqa: E402

_IMPORT_SCHEMA = """
from usd_skin_transfer.settings import DEFAULT_SETTINGS
from usd_skin_transfer.usd import schema, schema_authoring, schema_definition
"""

GARMENTS, TOPS, SHIRT = "/Char/Garments", "/Char/Garments/Tops", "/Char/Garments/Tops/Shirt"
PANTS, BODY = "/Char/Garments/Pants", "/Char/Body"
#: field -> (property, value on Garments, on Tops, on the shirt, CLI value)
FIELD_VALUES = {
    "max_distance_ratio": ("skinTransfer:maxDistanceRatio", 0.1, 0.2, 0.3, 0.4),
    "max_angle": ("skinTransfer:maxAngle", 10.0, 20.0, 40.0, 50.0),
    "max_influences": ("skinTransfer:maxInfluences", 1, 2, 3, 4),
    "allow_flipped_normals": ("skinTransfer:allowFlippedNormals", True, False, True, True),
    "inner_layers": ("skinTransfer:innerLayers", False, True, False, False),
    "smooth_steps": ("skinTransfer:smoothSteps", 1, 2, 3, 4),
}


# --------------------------------------------------------------------------- helpers

def _run(code, cwd, extra_env=None):
    """Run ``code`` in a fresh interpreter with the checkout importable; return the process."""
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.update(extra_env or {})
    proc = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc


def _last_json(proc):
    """The JSON document printed on the last stdout line of ``proc``."""
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _stage():
    """In-memory stage: /Char/{Body, Garments/{Tops/Shirt, Pants}}."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.Xform.Define(stage, "/Char")
    UsdGeom.Mesh.Define(stage, BODY)
    UsdGeom.Scope.Define(stage, GARMENTS)
    UsdGeom.Xform.Define(stage, TOPS)
    for path in (SHIRT, PANTS):
        mesh = UsdGeom.Mesh.Define(stage, path)
        mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)])
    return stage


def _set(stage, path, name, value, type_name=None):
    """Author ``name = value`` on ``path`` as a raw attribute (no API applied)."""
    if type_name is None:
        type_name = schema_definition.PROPERTIES[name].type_name
    stage.GetPrimAtPath(path).CreateAttribute(name, type_name).Set(value)


# --------------------------------------------------------------------------- schema files

def _class_properties(layer_path):
    """``{name: (kind, typeName, default)}`` of the SkinTransferAPI class in a layer."""
    layer = Sdf.Layer.OpenAsAnonymous(str(layer_path))  # keep alive: specs hold weak refs
    spec = layer.GetPrimAtPath("/SkinTransferAPI")
    assert spec is not None, layer_path
    props = {}
    for prop in spec.properties:
        if isinstance(prop, Sdf.AttributeSpec):
            props[prop.name] = ("attribute", str(prop.typeName), prop.default)
        else:
            props[prop.name] = ("relationship", None, None)
    return props


def test_schema_source_and_generated_schema_agree():
    assert _class_properties(SCHEMAS / "schema.usda") == _class_properties(
        SCHEMAS / "generatedSchema.usda")


def test_schema_files_match_python_side_defaults():
    props = _class_properties(SCHEMAS / "generatedSchema.usda")
    expected = {name: ("attribute", p.kind, p.fallback) for name, p in schema_definition.PROPERTIES.items()}
    expected[schema_definition.SOURCE_REL] = ("relationship", None, None)
    assert props.keys() == expected.keys()
    for name, (kind, type_name, default) in props.items():
        assert (kind, type_name) == expected[name][:2], name
        assert default == pytest.approx(expected[name][2]), name
    for field, prop in schema_definition.PROPERTY_BY_FIELD.items():
        assert prop.fallback == getattr(DEFAULT_SETTINGS, field)


def test_schema_usda_is_codeless_single_apply_without_type_restriction():
    layer = Sdf.Layer.OpenAsAnonymous(str(SCHEMAS / "schema.usda"))
    assert layer.GetPrimAtPath("/GLOBAL").customData["skipCodeGeneration"] is True
    assert layer.GetPrimAtPath("/GLOBAL").customData["libraryName"] == "usdSkinTransfer"
    custom = layer.GetPrimAtPath("/SkinTransferAPI").customData
    assert custom["apiSchemaType"] == "singleApply"
    assert "apiSchemaCanOnlyApplyTo" not in custom


def test_plug_info_declares_the_type():
    plugin, = json.loads((SCHEMAS / "plugInfo.json").read_text())["Plugins"]
    assert plugin["Name"] == "usdSkinTransfer"
    assert (plugin["Type"], plugin["Root"], plugin["ResourcePath"]) == ("resource", ".", ".")
    info = plugin["Info"]["Types"]["UsdSkinTransferSkinTransferAPI"]
    assert info["alias"] == {"UsdSchemaBase": "SkinTransferAPI"}
    assert info["schemaKind"] == "singleApplyAPI"
    assert info["bases"] == ["UsdAPISchemaBase"]
    assert "apiSchemaCanOnlyApplyTo" not in info


@pytest.mark.skipif(importlib.util.find_spec("jinja2") is None,
                    reason="usdGenSchema needs jinja2")
def test_usd_gen_schema_regenerates_the_shipped_files(tmp_path):
    subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", str(SCHEMAS / "schema.usda"),
                    str(tmp_path)], check=True, capture_output=True, timeout=120)
    generated = (tmp_path / "generatedSchema.usda").read_text()
    assert generated == (SCHEMAS / "generatedSchema.usda").read_text()
    text = "\n".join(line for line in (tmp_path / "plugInfo.json").read_text().splitlines()
                     if not line.startswith("#"))
    for placeholder, value in (("@PLUG_INFO_LIBRARY_PATH@", ""), ("@PLUG_INFO_RESOURCE_PATH@", "."),
                               ("@PLUG_INFO_ROOT@", ".")):
        text = text.replace(placeholder, value)
    assert json.loads(text) == json.loads((SCHEMAS / "plugInfo.json").read_text())


# --------------------------------------------------------------------------- registration

_REGISTERED_PROBE = _IMPORT_SCHEMA + """
import json
from pxr import Tf, Usd, UsdGeom
reg = Usd.SchemaRegistry()
definition = reg.FindAppliedAPIPrimDefinition("SkinTransferAPI")
props = {}
for name in definition.GetPropertyNames():
    spec = definition.GetSchemaPropertySpec(name)
    props[name] = [str(getattr(spec, "typeName", "")), definition.GetAttributeFallbackValue(name)]
stage = Usd.Stage.CreateInMemory()
group = UsdGeom.Scope.Define(stage, "/G").GetPrim()
mesh = UsdGeom.Mesh.Define(stage, "/G/M").GetPrim()
ok_group, ok_mesh = bool(group.CanApplyAPI("SkinTransferAPI")), bool(mesh.CanApplyAPI("SkinTransferAPI"))
mesh.ApplyAPI("SkinTransferAPI")
attr = mesh.GetAttribute("skinTransfer:maxAngle")
print(json.dumps({
    "registered": schema_definition.SCHEMA_REGISTERED,
    "type": str(Usd.SchemaRegistry.GetTypeFromSchemaTypeName("SkinTransferAPI").typeName),
    "kind": str(reg.GetSchemaKind("SkinTransferAPI")),
    "props": props, "can_apply": [ok_group, ok_mesh], "has_api": mesh.HasAPI("SkinTransferAPI"),
    "unauthored": [attr.Get(), attr.HasAuthoredValue(), attr.IsCustom()],
}))
"""


def test_registered_when_imported_first(tmp_path):
    proc = _run(_REGISTERED_PROBE, tmp_path)
    out = _last_json(proc)
    assert out["registered"] is True
    assert "not registered" not in proc.stderr
    assert out["type"] == "UsdSkinTransferSkinTransferAPI"
    assert out["kind"].endswith("SingleApplyAPI")
    assert out["can_apply"] == [True, True]
    assert out["has_api"] is True
    assert out["unauthored"] == [30.0, False, False]


def test_registry_shows_every_property_with_its_fallback(tmp_path):
    props = _last_json(_run(_REGISTERED_PROBE, tmp_path))["props"]
    assert props.pop(schema_definition.SOURCE_REL) == ["", None]
    assert props.keys() == schema_definition.FALLBACKS.keys()
    for name, (type_name, fallback) in props.items():
        assert type_name == schema_definition.PROPERTIES[name].kind
        assert fallback == pytest.approx(schema_definition.FALLBACKS[name]), name


_UNREGISTERED_PROBE = """
from pxr import Usd, UsdGeom, Sdf
Usd.SchemaRegistry()                      # registry built before our import
""" + _IMPORT_SCHEMA + """
import json
stage = Usd.Stage.CreateInMemory()
UsdGeom.Scope.Define(stage, "/Char/Garments")
mesh = UsdGeom.Mesh.Define(stage, "/Char/Garments/Shirt").GetPrim()
UsdGeom.Mesh.Define(stage, "/Char/Body")
stage.GetPrimAtPath("/Char/Garments").CreateAttribute(
    "skinTransfer:maxAngle", Sdf.ValueTypeNames.Float).Set(45.0)
schema_authoring.apply_api(stage, ["/Char/Garments/Shirt"], {"smoothSteps": "3", "source": "/Char/Body"})
settings, sources = schema.resolve_settings(mesh, DEFAULT_SETTINGS, {"max_influences": 2})
print(json.dumps({
    "registered": schema_definition.SCHEMA_REGISTERED,
    "settings": [settings.max_angle, settings.smooth_steps, settings.max_influences,
                 settings.max_distance_ratio],
    "sources": [sources["max_angle"], sources["smooth_steps"], sources["max_influences"],
                sources["max_distance_ratio"]],
    "excluded": list(schema.is_excluded(mesh)),
    "bodies": schema.source_bodies(mesh),
    "api_schemas": list(mesh.GetMetadata("apiSchemas").GetAddedOrExplicitItems()),
}))
"""


def test_unregistered_fallback_reads_values_and_warns_once(tmp_path):
    proc = _run(_UNREGISTERED_PROBE, tmp_path)
    out = _last_json(proc)
    assert out["registered"] is False
    assert proc.stderr.count("not registered") == 1
    assert "PXR_PLUGINPATH_NAME" in proc.stderr
    assert out["settings"] == [45.0, 3, 2, DEFAULT_SETTINGS.max_distance_ratio]
    assert out["sources"] == ["inherited:/Char/Garments", "prim", "cli", "default"]
    assert out["excluded"] == [False, "default"]
    assert out["bodies"] == ["/Char/Body"]
    assert out["api_schemas"] == ["SkinTransferAPI"]


def test_plugin_path_env_registers_when_registry_built_first(tmp_path):
    code = "from pxr import Usd\nUsd.SchemaRegistry()\n" + _IMPORT_SCHEMA + \
        "print(schema_definition.SCHEMA_REGISTERED)"
    proc = _run(code, tmp_path, {"PXR_PLUGINPATH_NAME": str(SCHEMAS)})
    assert proc.stdout.split()[-1] == "True"
    assert "not registered" not in proc.stderr


# --------------------------------------------------------------------------- precedence

@pytest.mark.parametrize("field", sorted(FIELD_VALUES))
def test_precedence_over_three_levels(field):
    name, on_group, on_sub, on_prim, cli_value = FIELD_VALUES[field]
    stage = _stage()
    shirt = stage.GetPrimAtPath(SHIRT)
    base = DEFAULT_SETTINGS

    def resolved(cli):
        settings, sources = schema.resolve_settings(shirt, base, cli)
        return getattr(settings, field), sources[field]

    assert resolved({}) == (getattr(base, field), "default")
    assert resolved({field: cli_value}) == (cli_value, "cli")
    _set(stage, GARMENTS, name, on_group)
    assert resolved({field: cli_value}) == (on_group, f"inherited:{GARMENTS}")
    _set(stage, TOPS, name, on_sub)
    assert resolved({field: cli_value}) == (on_sub, f"inherited:{TOPS}")
    _set(stage, SHIRT, name, on_prim)
    assert resolved({field: cli_value}) == (on_prim, "prim")
    pants = stage.GetPrimAtPath(PANTS)
    settings, sources = schema.resolve_settings(pants, base, {})
    assert (getattr(settings, field), sources[field]) == (on_group, f"inherited:{GARMENTS}")


def test_sources_cover_every_field_and_base_counts_as_default():
    base = DEFAULT_SETTINGS.replace(smooth_steps=3, prune="hard")
    settings, sources = schema.resolve_settings(_stage().GetPrimAtPath(SHIRT), base,
                                                {"solver": "scipy", "max_angle": None})
    assert (settings.smooth_steps, settings.prune, settings.solver) == (3, "hard", "scipy")
    assert sources["smooth_steps"] == sources["prune"] == sources["max_angle"] == "default"
    assert sources["solver"] == "cli"
    assert set(sources) == set(dataclasses.asdict(settings))


def test_values_applied_with_the_api_resolve_like_raw_attributes():
    stage = _stage()
    schema_authoring.apply_api(stage, [GARMENTS], {"maxDistanceRatio": "0.25"})
    settings, sources = schema.resolve_settings(stage.GetPrimAtPath(SHIRT))
    assert settings.max_distance_ratio == 0.25
    assert sources["max_distance_ratio"] == f"inherited:{GARMENTS}"
    assert sources["max_angle"] == "default"  # the applied API's fallback is not authored


def test_exclude_inherits_and_can_be_overridden():
    stage = _stage()
    shirt, pants = stage.GetPrimAtPath(SHIRT), stage.GetPrimAtPath(PANTS)
    assert schema.is_excluded(shirt) == (False, "default")
    _set(stage, GARMENTS, "skinTransfer:exclude", True)
    assert schema.is_excluded(shirt) == (True, f"inherited:{GARMENTS}")
    _set(stage, SHIRT, "skinTransfer:exclude", False)
    assert schema.is_excluded(shirt) == (False, "prim")
    assert schema.is_excluded(pants) == (True, f"inherited:{GARMENTS}")


@pytest.mark.parametrize("name, value, type_name, why", [
    ("skinTransfer:maxDistanceRatio", -0.1, None, "positive"),
    ("skinTransfer:maxDistanceRatio", 0.0, None, "positive"),
    ("skinTransfer:maxAngle", 200.0, None, "[0, 180]"),
    ("skinTransfer:maxInfluences", -1, None, ">= 0"),
    ("skinTransfer:smoothSteps", -2, None, ">= 0"),
    ("skinTransfer:maxAngle", "30", Sdf.ValueTypeNames.String, "must be a float"),
    ("skinTransfer:smoothSteps", 2.5, Sdf.ValueTypeNames.Double, "must be an int"),
    ("skinTransfer:allowFlippedNormals", 1, Sdf.ValueTypeNames.Int, "must be a bool"),
    ("skinTransfer:exclude", "yes", Sdf.ValueTypeNames.String, "must be a bool"),
])
def test_invalid_authored_values_name_prim_and_property(name, value, type_name, why):
    stage = _stage()
    _set(stage, TOPS, name, value, type_name)
    shirt = stage.GetPrimAtPath(SHIRT)
    call = schema.is_excluded if name == "skinTransfer:exclude" else schema.resolve_settings
    with pytest.raises(SchemaError) as info:
        call(shirt)
    assert str(info.value).startswith(f"<{TOPS}>: {name}")
    assert why in str(info.value)


def test_double_typed_values_are_accepted():
    stage = _stage()
    _set(stage, SHIRT, "skinTransfer:maxAngle", 12.5, Sdf.ValueTypeNames.Double)
    _set(stage, SHIRT, "skinTransfer:maxDistanceRatio", 3, Sdf.ValueTypeNames.Int)
    settings, _ = schema.resolve_settings(stage.GetPrimAtPath(SHIRT))
    assert (settings.max_angle, settings.max_distance_ratio) == (12.5, 3.0)


def test_time_sampled_value_is_read_at_earliest_time():
    stage = _stage()
    attr = stage.GetPrimAtPath(SHIRT).CreateAttribute("skinTransfer:smoothSteps",
                                                      Sdf.ValueTypeNames.Int)
    attr.Set(7, 10.0)
    attr.Set(9, 20.0)
    assert schema.resolve_settings(stage.GetPrimAtPath(SHIRT))[0].smooth_steps == 7


def test_bad_cli_overrides_raise_settings_error():
    shirt = _stage().GetPrimAtPath(SHIRT)
    with pytest.raises(SettingsError, match="unknown setting"):
        schema.resolve_settings(shirt, None, {"maxAngle": 3})
    with pytest.raises(SettingsError):
        schema.resolve_settings(shirt, None, {"max_angle": 500.0})


# --------------------------------------------------------------------------- inpaint mask

def _mask_primvar(stage, path, values, interpolation, type_name=Sdf.ValueTypeNames.FloatArray):
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(path)).CreatePrimvar(
        schema_definition.INPAINT_MASK_PRIMVAR, type_name, interpolation)
    primvar.Set(values)
    return primvar


def test_inpaint_mask_vertex_threshold():
    stage = _stage()
    shirt = stage.GetPrimAtPath(SHIRT)
    assert schema.inpaint_mask(shirt, 4) is None
    _mask_primvar(stage, SHIRT, [0.0, 0.5, 0.51, 1.0], UsdGeom.Tokens.vertex)
    np.testing.assert_array_equal(schema.inpaint_mask(shirt, 4), [False, False, True, True])


def test_inpaint_mask_indexed_is_flattened():
    stage = _stage()
    primvar = _mask_primvar(stage, SHIRT, [0.0, 1.0], UsdGeom.Tokens.vertex)
    primvar.SetIndices(Vt.IntArray([1, 0, 0, 1]))
    mask = schema.inpaint_mask(stage.GetPrimAtPath(SHIRT), 4)
    np.testing.assert_array_equal(mask, [True, False, False, True])


def test_inpaint_mask_wrong_size_names_prim():
    stage = _stage()
    _mask_primvar(stage, SHIRT, [1.0, 0.0, 1.0], UsdGeom.Tokens.vertex)
    with pytest.raises(SchemaError, match=f"^<{SHIRT}>: .*3 values for 4 points"):
        schema.inpaint_mask(stage.GetPrimAtPath(SHIRT), 4)


def test_inpaint_mask_face_varying_is_rejected():
    stage = _stage()
    _mask_primvar(stage, SHIRT, [1.0] * 4, UsdGeom.Tokens.faceVarying)
    with pytest.raises(SchemaError, match=f"^<{SHIRT}>: .*faceVarying"):
        schema.inpaint_mask(stage.GetPrimAtPath(SHIRT), 4)


def test_inpaint_mask_constant_broadcasts_and_inherits():
    stage = _stage()
    _mask_primvar(stage, GARMENTS, 1.0, UsdGeom.Tokens.constant, Sdf.ValueTypeNames.Float)
    np.testing.assert_array_equal(schema.inpaint_mask(stage.GetPrimAtPath(PANTS), 3), [True] * 3)
    _mask_primvar(stage, SHIRT, [0.0], UsdGeom.Tokens.constant)
    np.testing.assert_array_equal(schema.inpaint_mask(stage.GetPrimAtPath(SHIRT), 2), [False] * 2)


# --------------------------------------------------------------------------- source rel

def test_source_bodies_inherit_and_override():
    stage = _stage()
    shirt = stage.GetPrimAtPath(SHIRT)
    assert schema.source_bodies(shirt) is None
    stage.GetPrimAtPath(GARMENTS).CreateRelationship(schema_definition.SOURCE_REL).SetTargets(
        [Sdf.Path(BODY), Sdf.Path("/Char/Other")])
    assert schema.source_bodies(shirt) == [BODY, "/Char/Other"]
    stage.GetPrimAtPath(TOPS).CreateRelationship(schema_definition.SOURCE_REL).SetTargets([Sdf.Path(BODY)])
    assert schema.source_bodies(shirt) == [BODY]
    stage.GetPrimAtPath(TOPS).GetRelationship(schema_definition.SOURCE_REL).SetTargets([])
    assert schema.source_bodies(shirt) is None
    assert schema.source_bodies(stage.GetPrimAtPath(PANTS)) == [BODY, "/Char/Other"]


# --------------------------------------------------------------------------- apply_api

def test_apply_api_converts_strings_to_property_types():
    stage = _stage()
    schema_authoring.apply_api(stage, [SHIRT, PANTS], {
        "maxAngle": "45", "skinTransfer:exclude": "TRUE", "smoothSteps": "3",
        "allowFlippedNormals": "off", "maxInfluences": "4", "maxDistanceRatio": "0.1",
        "source": f"{BODY}, ",
    })
    for path in (SHIRT, PANTS):
        prim = stage.GetPrimAtPath(path)
        assert "SkinTransferAPI" in prim.GetPrimTypeInfo().GetAppliedAPISchemas()
        assert prim.HasAPI("SkinTransferAPI") == schema_definition.SCHEMA_REGISTERED
        typed = {name: (str(prim.GetAttribute(name).GetTypeName()), prim.GetAttribute(name).Get())
                 for name in schema_definition.PROPERTIES}
        assert typed["skinTransfer:maxAngle"] == ("float", 45.0)
        assert typed["skinTransfer:exclude"] == ("bool", True)
        assert typed["skinTransfer:smoothSteps"] == ("int", 3)
        assert typed["skinTransfer:allowFlippedNormals"] == ("bool", False)
        assert schema.source_bodies(prim) == [BODY]
        settings, sources = schema.resolve_settings(prim)
        assert (settings.max_distance_ratio, settings.max_influences) == (0.1, 4)
        assert sources["max_angle"] == "prim"


def test_apply_api_refuses_a_skinned_body_and_values_its_attributes_cannot_hold():
    stage = _stage()
    stage.GetPrimAtPath(BODY).CreateAttribute("primvars:skel:jointIndices", Sdf.ValueTypeNames.IntArray).Set([0])
    with pytest.raises(SchemaError, match=f"^<{BODY}>: has joint influences we did not write"):
        schema_authoring.apply_api(stage, [BODY], {})
    for name, text in (("maxDistanceRatio", "1e39"), ("maxDistanceRatio", "1e-50"),
                       ("maxInfluences", "99999999999")):
        with pytest.raises(SchemaError, match=f"^<{SHIRT}>: .*{name}"):
            schema_authoring.apply_api(stage, [SHIRT], {name: text})
    assert not stage.GetPrimAtPath(SHIRT).GetAuthoredAttributes()[1:]


def test_apply_api_to_a_read_only_file_writes_nothing(tmp_path):
    path = tmp_path / "char.usda"
    usdbuild.make_character(str(path))
    path.chmod(0o444)
    before = path.read_bytes()
    with pytest.raises(SaveError, match="read-only file"):
        schema_authoring.apply_api_to_file(path, ["/Char/Garments/Shirt"], {"maxAngle": "20"})
    assert path.read_bytes() == before


def test_apply_api_refuses_instance_proxies():
    stage = _stage()
    instance = UsdGeom.Xform.Define(stage, "/Char/Instance").GetPrim()
    instance.GetReferences().AddInternalReference(TOPS)
    instance.SetInstanceable(True)
    with pytest.raises(SchemaError, match="^</Char/Instance/Shirt>: is inside an instance"):
        schema_authoring.apply_api(stage, ["/Char/Instance/Shirt"], {"maxAngle": "10"})


def test_apply_api_twice_lists_the_schema_once():
    stage = _stage()
    schema_authoring.apply_api(stage, [GARMENTS], {})
    schema_authoring.apply_api(stage, [GARMENTS], {"maxAngle": "12"})
    items = stage.GetPrimAtPath(GARMENTS).GetMetadata("apiSchemas").GetAddedOrExplicitItems()
    assert list(items) == ["SkinTransferAPI"]


def test_apply_api_empty_source_restores_discovery():
    stage = _stage()
    schema_authoring.apply_api(stage, [GARMENTS], {"source": BODY})
    schema_authoring.apply_api(stage, [TOPS], {"source": ""})
    assert schema.source_bodies(stage.GetPrimAtPath(SHIRT)) is None
    assert schema.source_bodies(stage.GetPrimAtPath(PANTS)) == [BODY]


@pytest.mark.parametrize("paths, values, match", [
    ([SHIRT], {"maxAngel": "3"}, r"unknown SkinTransferAPI property 'maxAngel'; valid: exclude, "),
    ([SHIRT, "/Char/Nope"], {}, r"^</Char/Nope>: no such prim"),
    (["not a path"], {}, r"^<not a path>: no such prim"),
    ([SHIRT], {"maxAngle": "abc"}, rf"^<{SHIRT}>: skinTransfer:maxAngle = 'abc' must be a float"),
    ([SHIRT], {"maxAngle": "200"}, r"\[0, 180\]"),
    ([SHIRT], {"maxDistanceRatio": "-1"}, "positive"),
    ([SHIRT], {"maxDistanceRatio": "nan"}, "positive"),
    ([SHIRT], {"smoothSteps": "1.5"}, "must be an int"),
    ([SHIRT], {"exclude": "maybe"}, "must be one of"),
    ([SHIRT], {"source": "Char/Body"}, "not an absolute prim path"),
    ([SHIRT], {"source": "/Char/Missing"}, "does not exist"),
    ([], {}, "no prim"),
])
def test_apply_api_rejects_bad_input_and_authors_nothing(paths, values, match):
    stage = _stage()
    before = stage.GetRootLayer().ExportToString()
    with pytest.raises(SchemaError, match=match):
        schema_authoring.apply_api(stage, paths, values)
    assert stage.GetRootLayer().ExportToString() == before


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd"])
def test_apply_api_to_file_saves_the_root_layer(tmp_path, suffix):
    path = tmp_path / f"char{suffix}"
    stage = _stage()  # keep alive while its root layer is exported
    stage.GetRootLayer().Export(str(path))
    crate_before = Sdf.FileFormat.FindById("usdc").CanRead(str(path))
    saved = schema_authoring.apply_api_to_file(path, [TOPS], {"maxAngle": "15", "exclude": "1"})
    assert [Path(p).resolve() for p in saved] == [path.resolve()]
    assert sorted(os.listdir(tmp_path)) == [path.name]  # no temp file left behind
    assert Sdf.FileFormat.FindById("usdc").CanRead(str(path)) == crate_before
    reopened = Sdf.Layer.OpenAsAnonymous(str(path))
    spec = reopened.GetPrimAtPath(TOPS)
    assert spec.attributes["skinTransfer:maxAngle"].default == 15.0
    assert list(spec.GetInfo("apiSchemas").GetAddedOrExplicitItems()) == ["SkinTransferAPI"]


def test_apply_api_to_file_errors_leave_the_file_alone(tmp_path):
    path = tmp_path / "char.usda"
    stage = _stage()  # keep alive while its root layer is exported
    stage.GetRootLayer().Export(str(path))
    before = path.read_bytes()
    with pytest.raises(SchemaError):
        schema_authoring.apply_api_to_file(path, [TOPS], {"maxAngle": "999"})
    assert path.read_bytes() == before
    with pytest.raises(InputError, match="no such file"):
        schema_authoring.apply_api_to_file(tmp_path / "missing.usda", [TOPS], {})
