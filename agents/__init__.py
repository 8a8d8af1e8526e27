"""Built-in agents, registered under the ``eaauvs.agents`` entry point like any plug-in."""
