# Room type from object co-occurrence: naive-Bayes posterior with the agent's commonsense table (sgnav.commonsense).
name: cooccurrence
top_k: 3  # answers kept per region (the predictor's prompt shows the top 2)
