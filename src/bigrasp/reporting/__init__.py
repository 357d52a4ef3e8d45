"""bigrasp.reporting: the run reports (markdown + overview PNG, a self-contained HTML page) and result tables."""
from bigrasp.reporting.html import image_data_uri, write_html_report
from bigrasp.reporting.markdown import write_pipeline_report
from bigrasp.reporting.tables import (ABLATION_VARIANTS, TABLE1_METHODS, ablation_table, mean_std_display,
                                      success_table, to_markdown_table, write_table_csv)

__all__ = ["ABLATION_VARIANTS", "TABLE1_METHODS", "ablation_table", "image_data_uri", "mean_std_display",
           "success_table", "to_markdown_table", "write_html_report", "write_pipeline_report", "write_table_csv"]
