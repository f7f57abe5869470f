"""The only code that authors USD. Importing it registers the codeless CreatureAPI schema,
which must happen before any stage opens."""

from pxr import Plug

from bestiary.paths import CREATURE_SCHEMA_DIR

_registered = Plug.Registry().RegisterPlugins(str(CREATURE_SCHEMA_DIR))
