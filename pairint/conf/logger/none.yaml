# @package _global_
# no experiment logger (as mlflow.enabled=false)
logger: null
