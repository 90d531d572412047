"""Networks (``components/``: pure nn.Module, no Lightning) and their LightningModules (``*_module.py``)."""
