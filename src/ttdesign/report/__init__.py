"""Tables, figures and files: the report's sections, the trades, the Table 10 compliance, the
plots and the writers (the only code that writes files). Imports everything below it."""

from ttdesign.report.writer import atomic_write, output_folder, write_report

__all__ = ["atomic_write", "output_folder", "write_report"]
