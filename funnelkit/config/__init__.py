"""Configuration text: the section reader (:mod:`~funnelkit.config.section`), the
build config (:mod:`~funnelkit.config.build`), the flight settings
(:mod:`~funnelkit.config.flight`) and the bounded YAML and number readers."""
