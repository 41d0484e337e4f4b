"""The C scaffolding the build renders (``*.j2``, Jinja2), shipped as the package
``hbe_sym.templates`` (setup.py maps this folder; ``hbe_sym.codegen.build`` finds it with
``importlib.resources``). Only the ``*.j2`` files are part of the build key."""
