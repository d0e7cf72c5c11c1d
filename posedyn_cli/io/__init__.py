"""File contracts: trajectory Parquet files, model files, atomic writes."""
