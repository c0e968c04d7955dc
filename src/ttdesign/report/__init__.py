"""Tables, figures and files: the report's sections, the trades, the Table 10 compliance, the
plots and the pipeline (with the outputs module, the only code that writes files). Imports everything below it; the
package itself imports nothing, so that a light module here (:mod:`ttdesign.report.outputs`,
:mod:`ttdesign.report.strict_json`) is light to import."""
