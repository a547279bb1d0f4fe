# OpenAI GPT-4o-mini (the paper's default VLM/LLM); the key is read from $OPENAI_API_KEY at call time.
model: openai/gpt-4o-mini
api_base: null
api_key_env: OPENAI_API_KEY
temperature: 0.0
max_tokens: 1024
timeout_s: 60.0
deadline_s: 120.0
retries: 2
backoff_s: 1.0
backoff_max_s: 20.0
calls_per_episode: 100
seconds_per_episode: 600.0
input_usd_per_million_tokens: null  # [USD per 1e6 tokens]; null: litellm's price table (it knows this model)
output_usd_per_million_tokens: null
json_mode: true
cache: read_write
cache_path: runs/llm_cache.sqlite
