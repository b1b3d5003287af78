
from .env.gym import register_envs as _register_envs

_register_envs()  # gymnasium.make("dist_tlc/Paper-v0") after `import dist_tlc` (or make("dist_tlc:dist_tlc/Paper-v0"))
