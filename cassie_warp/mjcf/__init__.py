"""Cassie's model: physical tables and the MJCF generator."""

from cassie_warp.mjcf.build import MODEL_XML, build_spec, generate_xml

__all__ = ["MODEL_XML", "build_spec", "generate_xml"]
