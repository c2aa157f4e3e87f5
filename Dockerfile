# The HILS console image (used by docker-compose.yml for the console and the virtual bench).
# Stage 1 builds the frontend when the repository has one; stage 2 is the Python application.
FROM node:20-slim AS frontend
WORKDIR /src
COPY . .
RUN if [ -f frontend/package.json ]; then \
        cd frontend && npm ci && npm run build; \
    else \
        mkdir -p frontend/dist; \
    fi

FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    HILS_DATA_DIR=/data \
    HILS_MODELS_DIR=/app/models \
    HILS_FRONTEND_DIR=/app/frontend/dist
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend backend
COPY models models
# editable: the package finds models/ beside backend/ as in a clone
RUN pip install --no-cache-dir -e . \
    && useradd --system --create-home --uid 10001 hils \
    && mkdir -p /data && chown hils:hils /data
COPY --from=frontend /src/frontend/dist frontend/dist
USER hils
EXPOSE 8000
CMD ["hils", "serve"]
