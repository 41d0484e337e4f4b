"""Build the one fixed native helper (the caller of generated functions) and map the packages;
the rest of the metadata (and the package data) is in pyproject.toml.

``templates/`` (the C scaffolding the build renders) stays at the top of the repository and is
shipped as the package ``hbe_sym.templates``: ``package_dir`` maps it, so a wheel holds it as
``hbe_sym/templates/`` and an editable install finds it where it is; ``hbe_sym.codegen.build``
finds it with ``importlib.resources`` in both cases.
"""

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, find_namespace_packages, setup

setup(
    # every package under hbe_sym/ (data folders too), and the templates (with their
    # subfolders) mapped into it
    packages=[*find_namespace_packages(include=["hbe_sym", "hbe_sym.*"]), "hbe_sym.templates",
              *(f"hbe_sym.templates.{p}" for p in find_namespace_packages(where="templates"))],
    package_dir={"hbe_sym.templates": "templates"},
    ext_modules=cythonize(
        [Extension("hbe_sym._native", ["hbe_sym/_native.pyx"], include_dirs=[np.get_include()],
                   define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")])],
        compiler_directives={"language_level": "3"},
    ),
)
