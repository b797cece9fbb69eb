"""The data bundled with pcaimit, installed as the package ``pcaimit_data``.

The robot (``robots/``), the workspaces of the two case studies (``workspaces/``) and the
synthetic demonstrations (``demos/``) ship in the wheel. The library finds them through
:mod:`pcaimit.bundled_data` (``importlib.resources``), never through paths relative to its
own source files, so they are found from a checkout, an editable install and a wheel alike.
"""
