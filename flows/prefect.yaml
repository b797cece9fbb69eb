# Prefect deployments of the two case studies (docs/tracking-and-replay.md):
#   prefect work-pool create pcaimit --type process
#   prefect deploy --prefect-file flows/prefect.yaml --all   # from the repository root
#   (with a wheel install: the file is pcaimit_flows/prefect.yaml in site-packages, or a copy)
#   prefect worker start --pool pcaimit        # another shell; runs what is scheduled
#   prefect deployment run pcaimit-case/table  # or pcaimit-case/shelf; -p max_generations=3
# The flow is imported from the installed package (pip install '.[pipeline]'); the worker
# runs it in the folder where `prefect deploy` was called (outputs in runs/, the cache in
# .pcaimit/, MLflow in mlflow.db there).
name: pcaimit
prefect-version: 3.9.8

pull:
  - prefect.deployments.steps.set_working_directory:
      directory: "{{ $PWD }}"

deployments:
  - name: table
    entrypoint: pcaimit_flows.deployment:case_flow
    description: "Case 1 of the thesis: reaching a table (Chapter 4)"
    parameters:
      case: table
    work_pool:
      name: pcaimit
  - name: shelf
    entrypoint: pcaimit_flows.deployment:case_flow
    description: "Case 2 of the thesis: reaching the boards of a shelf (Chapter 4)"
    parameters:
      case: shelf
    work_pool:
      name: pcaimit
