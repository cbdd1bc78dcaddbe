preset: paper_matched
