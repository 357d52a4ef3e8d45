"""The Hydra configuration (``config.yaml`` and its groups), shipped inside the package as
``bigrasp.conf`` so that an installed ``bigrasp`` finds it without a checkout
(``bigrasp.flows.config.conf_dir``)."""
