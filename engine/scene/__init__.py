"""USD stage -> entities (the loader arrives in the next commit)."""
