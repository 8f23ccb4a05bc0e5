"""The tuning page and its JSON API (``lasalle serve``); calls the public API, holds no physics.

``create_app(limits=Limits(...))`` builds the FastAPI application; see ``docs/serve.md``.
"""

from .app import create_app as create_app
from .systems import Limits as Limits
