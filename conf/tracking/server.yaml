# A shared `mlflow server` (README, "A tracking server"): start it bound to 127.0.0.1 with a
# database backend, or point uri at the authenticating proxy in front of it.
defaults:
  - local
  - _self_
uri: http://127.0.0.1:5000
