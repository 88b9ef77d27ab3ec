"""The KPI study: the shared workflow, its recording, the KPIs, the study driver and its report."""
