"""The scenes shipped with tmill (TOML, cgs units), installed as the package data tmill.scenes.

A package so that the wheel and the editable install both carry it; tmill.paths finds scenes here.
"""
