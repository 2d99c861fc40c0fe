"""OmegaConf resolvers used by ``conf/`` (registered on import)."""
from __future__ import annotations

import os

from omegaconf import OmegaConf


def register_resolvers() -> None:
    # ${tp.div:a,b} = a / b, e.g. dt from the sample rate.
    OmegaConf.register_new_resolver("tp.div", lambda a, b: float(a) / float(b), replace=True)
    # ${tp.pid:} keeps run directories of runs started in the same microsecond apart.
    OmegaConf.register_new_resolver("tp.pid", lambda: os.getpid(), replace=True, use_cache=True)


register_resolvers()
