"""What a person looks at: explanations of beliefs, trace tables, drawings and HTML reports."""
