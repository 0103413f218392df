"""The reporting layer: reports written as Markdown, HTML, figures and CSV from what the analysis computed.

The validation report and campaigns, the report of a validation against a measured log, the report's figures and
the table and number formatting they share. A reporting module may import every layer below it and
:mod:`deltarod.viz` (a report embeds the animation of its run). See docs/architecture.md.
"""
