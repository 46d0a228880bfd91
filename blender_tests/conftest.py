"""Fixtures for the flatfit Blender tests. Runs inside Blender (run_tests.py); the bpy-free
tests (core, packing) also run under plain python3, the rest are skipped there."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import helpers  # noqa: E402

try:
    import bpy
    import addon_utils
except ImportError:
    bpy = None

helpers.add_addon_to_path()


def pytest_collection_modifyitems(config, items):
    if bpy is None:
        skip = pytest.mark.skip(reason="needs Blender (run via scripts/blender_tests.sh)")
        for item in items:
            if "blender" in item.keywords:
                item.add_marker(skip)


def pytest_configure(config):
    config.addinivalue_line("markers", "blender: test needs bpy (runs inside Blender)")


def _reraise(err):
    raise err


def addon_enabled():
    return addon_utils.check(helpers.ADDON_NAME)[1]


def enable_addon():
    helpers.add_addon_to_path()
    if not addon_enabled():
        mod = addon_utils.enable(helpers.ADDON_NAME, default_set=True, handle_error=_reraise)
        assert mod is not None, "addon_utils.enable('flatfit') failed"
    assert hasattr(bpy.types.Scene, "flatfit")


@pytest.fixture
def addon():
    """The add-on, enabled from addon/ on sys.path; the scene emptied before the test."""
    enable_addon()
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for me in list(bpy.data.meshes):
        bpy.data.meshes.remove(me)
    settings = bpy.context.scene.flatfit
    settings.last_check.clear()
    settings.last_fit.clear()
    for key in settings.bl_rna.properties.keys():  # every setting back to its default
        if key not in ("rna_type", "last_check", "last_fit"):
            settings.property_unset(key)
    yield sys.modules[helpers.ADDON_NAME]
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
