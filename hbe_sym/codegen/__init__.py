"""C generation, compilation and caching of a model's function families."""

from .build import BuildError, Library, build_key, build_library, cache_dir

__all__ = ["BuildError", "Library", "build_key", "build_library", "cache_dir"]
