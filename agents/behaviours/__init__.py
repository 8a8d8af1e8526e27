"""The built-in behaviours (entry points under ``eaauvs.behaviours``)."""
