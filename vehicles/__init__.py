"""Built-in vehicles (plants), registered under the ``eaauvs.vehicles`` entry point."""
